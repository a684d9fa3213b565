//! The surface classes of both worlds: a display colour and plain-English captions each.
//!
//! Class ids are indices into [`CLASSES`] and are the same in every world, so a class image
//! means the same thing whichever world rendered it. Goal classes of the missions are named by
//! their snake_case `name` (`blue_car`, `picnic_table`, `lake_house`, ...).

use serde::Serialize;

/// Index into [`CLASSES`]; stored per texel and per pixel as one byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct ClassId(pub u8);

/// Which generator uses a class (for the per-world class list and the legend).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum UsedIn {
    PolyCity,
    Forest,
    Both,
}

/// One surface class.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClassInfo {
    /// snake_case name; mission goals refer to classes by it.
    pub name: &'static str,
    /// Display colour (sRGB) for exports and the simulated RGB image.
    pub colour: [u8; 3],
    /// Plain-English descriptions; the simulated image encoder embeds these. An instance uses
    /// caption `instance_id % captions.len()`, so instances of one class differ a little.
    pub captions: &'static [&'static str],
    pub used_in: UsedIn,
}

impl ClassId {
    /// Outside the world (and anything never painted).
    pub const VOID: ClassId = ClassId(0);

    pub fn info(self) -> &'static ClassInfo {
        &CLASSES[usize::from(self.0)]
    }

    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The class called `name`, if any.
    pub fn from_name(name: &str) -> Option<ClassId> {
        CLASSES
            .iter()
            .position(|c| c.name == name)
            .and_then(|i| u8::try_from(i).ok())
            .map(ClassId)
    }

    /// Every class id, in table order.
    pub fn all() -> impl Iterator<Item = ClassId> {
        (0..CLASSES.len()).filter_map(|i| u8::try_from(i).ok().map(ClassId))
    }
}

macro_rules! class {
    ($name:literal, $r:literal, $g:literal, $b:literal, $used:ident, [$($cap:literal),+ $(,)?]) => {
        ClassInfo { name: $name, colour: [$r, $g, $b], captions: &[$($cap),+], used_in: UsedIn::$used }
    };
}

/// The class table. Order is the id; append only (ids appear in exported files).
pub const CLASSES: &[ClassInfo] = &[
    class!("void", 0, 0, 0, Both, ["empty ground"]),
    // PolyCity
    class!(
        "grass",
        116,
        170,
        84,
        PolyCity,
        ["grass", "a patch of lawn"]
    ),
    class!(
        "road",
        70,
        70,
        74,
        PolyCity,
        ["an asphalt road", "a city street seen from above"]
    ),
    class!(
        "sidewalk",
        178,
        174,
        166,
        PolyCity,
        ["a concrete sidewalk", "a paved pavement next to a street"]
    ),
    class!(
        "building",
        150,
        120,
        104,
        PolyCity,
        ["a building roof", "the flat roof of an office building"]
    ),
    class!(
        "blue_car",
        30,
        70,
        220,
        PolyCity,
        ["a blue car parked on a street", "a blue car"]
    ),
    class!(
        "red_car",
        210,
        30,
        30,
        PolyCity,
        ["a red car parked on a street", "a red car"]
    ),
    class!(
        "white_car",
        236,
        236,
        236,
        PolyCity,
        ["a white car parked on a street", "a white car"]
    ),
    class!(
        "black_car",
        24,
        24,
        28,
        PolyCity,
        ["a black car parked on a street", "a black car"]
    ),
    class!(
        "silver_car",
        160,
        164,
        170,
        PolyCity,
        ["a silver car parked on a street", "a grey car"]
    ),
    class!(
        "yellow_car",
        236,
        200,
        30,
        PolyCity,
        ["a yellow taxi on a street", "a yellow car"]
    ),
    class!(
        "parking_lot",
        96,
        96,
        104,
        PolyCity,
        ["an empty parking lot with painted lines", "a parking lot"]
    ),
    class!(
        "park",
        92,
        160,
        70,
        PolyCity,
        ["a park with lawns and paths", "a green city park"]
    ),
    class!(
        "tree",
        40,
        110,
        40,
        Both,
        ["a tree seen from above", "the crown of a leafy tree"]
    ),
    class!(
        "picnic_table",
        160,
        110,
        60,
        PolyCity,
        [
            "a wooden picnic table on grass",
            "a park with picnic tables on grass"
        ]
    ),
    class!(
        "bench",
        130,
        80,
        40,
        PolyCity,
        ["a wooden bench in a park", "a park bench"]
    ),
    class!(
        "football_stadium",
        40,
        150,
        60,
        PolyCity,
        [
            "a football stadium with a green pitch",
            "a soccer field with white lines"
        ]
    ),
    class!(
        "stadium_stands",
        190,
        190,
        200,
        PolyCity,
        ["the stands of a sports stadium", "rows of stadium seats"]
    ),
    class!(
        "pool",
        60,
        200,
        230,
        PolyCity,
        [
            "a swimming pool",
            "an outdoor swimming pool with blue water"
        ]
    ),
    class!(
        "car_accident",
        230,
        120,
        20,
        PolyCity,
        [
            "two crashed cars and debris on the road",
            "a car accident on a street"
        ]
    ),
    class!(
        "pedestrian_crossing",
        250,
        250,
        250,
        PolyCity,
        [
            "a zebra crossing on a road",
            "a pedestrian crossing with white stripes"
        ]
    ),
    class!(
        "construction_site",
        180,
        140,
        80,
        PolyCity,
        [
            "a construction site with excavators",
            "a building site with bare soil and machines"
        ]
    ),
    class!(
        "roadblock",
        255,
        80,
        160,
        PolyCity,
        [
            "traffic barriers blocking a road",
            "a roadblock with barriers"
        ]
    ),
    class!(
        "pond",
        70,
        130,
        190,
        Both,
        ["a small pond", "a little pond with still water"]
    ),
    // Forest
    class!(
        "forest_canopy",
        34,
        90,
        40,
        Forest,
        [
            "dense forest canopy",
            "tall trees of a forest seen from above"
        ]
    ),
    class!(
        "clearing",
        150,
        180,
        90,
        Forest,
        [
            "a grassy clearing in the forest",
            "a meadow surrounded by trees"
        ]
    ),
    class!(
        "trail",
        170,
        140,
        100,
        Forest,
        [
            "a dirt trail through the forest",
            "a narrow footpath among trees"
        ]
    ),
    class!(
        "river",
        50,
        100,
        170,
        Forest,
        ["a river", "a flowing river between trees"]
    ),
    class!(
        "bridge",
        120,
        90,
        70,
        Forest,
        [
            "a bridge over a river",
            "a wooden footbridge across a river"
        ]
    ),
    class!(
        "lake",
        30,
        80,
        150,
        Forest,
        ["a lake surrounded by trees", "a large lake in the forest"]
    ),
    class!(
        "house",
        200,
        80,
        60,
        Forest,
        ["a wooden house in the forest", "a cabin among trees"]
    ),
    class!(
        "trail_house",
        220,
        150,
        40,
        Forest,
        [
            "a small house next to a dirt trail",
            "a cabin beside a forest trail"
        ]
    ),
    class!(
        "lake_house",
        230,
        60,
        200,
        Forest,
        [
            "a cabin on the shore of a lake",
            "a wooden house beside a lake"
        ]
    ),
    class!(
        "riverbank",
        130,
        150,
        90,
        Forest,
        ["a grassy river bank", "the bank of a river"]
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_snake_case_and_fit_a_byte() {
        assert!(CLASSES.len() <= 256);
        for (i, a) in CLASSES.iter().enumerate() {
            assert!(
                a.name.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
                "{}",
                a.name
            );
            assert!(!a.captions.is_empty());
            for b in &CLASSES[i + 1..] {
                assert_ne!(a.name, b.name);
            }
        }
        assert_eq!(
            ClassId::from_name("blue_car").map(ClassId::name),
            Some("blue_car")
        );
        assert_eq!(ClassId::from_name("nope"), None);
    }
}
