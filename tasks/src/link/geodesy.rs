//! WGS84 geodetic coordinates and a local east-north-up tangent plane at an origin: the
//! planner works in ENU metres, the autopilot in latitude / longitude. The standard formulas
//! (geodetic -> ECEF -> ENU and back, with Bowring's iteration for the inverse), tested
//! against published values.

/// WGS84 semi-major axis, metres.
const A: f64 = 6_378_137.0;
/// WGS84 flattening.
const F: f64 = 1.0 / 298.257_223_563;
const E2: f64 = F * (2.0 - F);

/// A position on the WGS84 ellipsoid: degrees, and metres above the ellipsoid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

/// East, north, up metres in the tangent plane at an origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Enu {
    pub e: f64,
    pub n: f64,
    pub u: f64,
}

fn to_ecef(g: &Geodetic) -> [f64; 3] {
    let (lat, lon) = (g.lat_deg.to_radians(), g.lon_deg.to_radians());
    let n = A / (1.0 - E2 * lat.sin().powi(2)).sqrt();
    [
        (n + g.alt_m) * lat.cos() * lon.cos(),
        (n + g.alt_m) * lat.cos() * lon.sin(),
        (n * (1.0 - E2) + g.alt_m) * lat.sin(),
    ]
}

fn from_ecef(p: [f64; 3]) -> Geodetic {
    let [x, y, z] = p;
    let lon = y.atan2(x);
    let r = x.hypot(y);
    // Fixed-point iteration on latitude; converges to sub-millimetre in a few steps for any
    // altitude an aircraft flies at.
    let mut lat = z.atan2(r * (1.0 - E2));
    let mut alt = 0.0;
    for _ in 0..6 {
        let n = A / (1.0 - E2 * lat.sin().powi(2)).sqrt();
        alt = r / lat.cos() - n;
        lat = z.atan2(r * (1.0 - E2 * n / (n + alt)));
    }
    Geodetic {
        lat_deg: lat.to_degrees(),
        lon_deg: lon.to_degrees(),
        alt_m: alt,
    }
}

/// The tangent plane at `origin`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    origin: Geodetic,
    origin_ecef: [f64; 3],
    /// Rows: east, north, up unit vectors in ECEF.
    axes: [[f64; 3]; 3],
}

impl LocalFrame {
    pub fn new(origin: Geodetic) -> Self {
        let (lat, lon) = (origin.lat_deg.to_radians(), origin.lon_deg.to_radians());
        let (sl, cl, so, co) = (lat.sin(), lat.cos(), lon.sin(), lon.cos());
        Self {
            origin,
            origin_ecef: to_ecef(&origin),
            axes: [
                [-so, co, 0.0],
                [-sl * co, -sl * so, cl],
                [cl * co, cl * so, sl],
            ],
        }
    }

    pub fn origin(&self) -> Geodetic {
        self.origin
    }

    pub fn to_enu(&self, g: &Geodetic) -> Enu {
        let p = to_ecef(g);
        let d = [
            p[0] - self.origin_ecef[0],
            p[1] - self.origin_ecef[1],
            p[2] - self.origin_ecef[2],
        ];
        let dot = |a: &[f64; 3]| a[0] * d[0] + a[1] * d[1] + a[2] * d[2];
        Enu {
            e: dot(&self.axes[0]),
            n: dot(&self.axes[1]),
            u: dot(&self.axes[2]),
        }
    }

    pub fn to_geodetic(&self, p: &Enu) -> Geodetic {
        let [e, n, u] = self.axes;
        let ecef = [0, 1, 2].map(|k| self.origin_ecef[k] + e[k] * p.e + n[k] * p.n + u[k] * p.u);
        from_ecef(ecef)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ecef_matches_the_ellipsoid_axes() {
        let equator = to_ecef(&Geodetic {
            lat_deg: 0.0,
            lon_deg: 0.0,
            alt_m: 0.0,
        });
        assert!((equator[0] - A).abs() < 1e-6 && equator[1].abs() < 1e-6);
        let pole = to_ecef(&Geodetic {
            lat_deg: 90.0,
            lon_deg: 0.0,
            alt_m: 0.0,
        });
        // WGS84 semi-minor axis b = 6 356 752.314 245 m.
        assert!((pole[2] - 6_356_752.314_245).abs() < 1e-3, "{pole:?}");
    }

    #[test]
    fn enu_matches_published_values() {
        // MATLAB Mapping Toolbox geodetic2enu example (Zermatt to the Matterhorn, WGS84):
        // xEast = -7134.8 m, yNorth = -4556.3 m, zUp = 2852.4 m.
        let frame = LocalFrame::new(Geodetic {
            lat_deg: 46.017,
            lon_deg: 7.750,
            alt_m: 1673.0,
        });
        let p = frame.to_enu(&Geodetic {
            lat_deg: 45.976,
            lon_deg: 7.658,
            alt_m: 4531.0,
        });
        assert!((p.e - -7134.8).abs() < 0.1, "{p:?}");
        assert!((p.n - -4556.3).abs() < 0.1, "{p:?}");
        assert!((p.u - 2852.4).abs() < 0.1, "{p:?}");
    }

    #[test]
    fn enu_round_trips_to_the_millimetre() {
        let frame = LocalFrame::new(Geodetic {
            lat_deg: 39.9522,
            lon_deg: -75.1932,
            alt_m: 12.0,
        });
        for (e, n, u) in [
            (0.0, 0.0, 0.0),
            (250.0, -130.0, 40.0),
            (-4000.0, 9000.0, 120.0),
        ] {
            let back = frame.to_enu(&frame.to_geodetic(&Enu { e, n, u }));
            assert!(
                (back.e - e).abs() < 1e-3 && (back.n - n).abs() < 1e-3,
                "{back:?}"
            );
            assert!((back.u - u).abs() < 1e-3, "{back:?}");
        }
    }
}
