//! What a nadir camera would see from a place: the unknown ground it would reveal.

use crate::mapping::SemanticMap;

/// Unknown cells within `radius_m` of `at` (inside the map).
pub fn unknown_within(map: &SemanticMap, at: [f32; 2], radius_m: f32) -> u32 {
    let g = map.geometry();
    let r = (radius_m / g.cell_size).ceil() as i64;
    let r2 = (radius_m / g.cell_size).powi(2);
    let Some((cx, cy)) = map.cell_of(at[0], at[1]) else {
        return 0;
    };
    let mut unknown = 0;
    for dy in -r..=r {
        let y = i64::from(cy) + dy;
        if y < 0 || y >= i64::from(g.height) {
            continue;
        }
        for dx in -r..=r {
            let x = i64::from(cx) + dx;
            if x < 0 || x >= i64::from(g.width) || (dx * dx + dy * dy) as f32 > r2 {
                continue;
            }
            if !map.is_known(x as u32, y as u32) {
                unknown += 1;
            }
        }
    }
    unknown
}
