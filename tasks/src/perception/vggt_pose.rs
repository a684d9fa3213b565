//! VGGT's camera encoding ("absT_quaR_FoV") to our pose and intrinsics.
//!
//! Per frame nine numbers: the translation `t` and the rotation quaternion `(x, y, z, w)`
//! (scalar last) of the extrinsic `[R | t]`, which maps the batch's first camera frame to this
//! camera's (OpenCV axes: x right, y down, z forward), then the vertical and horizontal fields
//! of view in radians. The principal point is the image centre.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use super::depth_pose::PinholeIntrinsics;

/// Numbers per frame in the encoding.
pub const POSE_ENCODING_LEN: usize = 9;

/// `first_from_camera` (row-major 4x4) and the intrinsics at `width` x `height` pixels, or why
/// the encoding is not a camera.
pub fn decode_pose_encoding(
    encoding: &[f32],
    width: u32,
    height: u32,
) -> Result<([[f32; 4]; 4], PinholeIntrinsics), String> {
    let [tx, ty, tz, qx, qy, qz, qw, fov_h, fov_w] = <[f32; POSE_ENCODING_LEN]>::try_from(encoding)
        .map_err(|_| {
            format!(
                "pose encoding has {} numbers, expected {POSE_ENCODING_LEN}",
                encoding.len()
            )
        })?;
    if encoding.iter().any(|v| !v.is_finite()) {
        return Err(format!("pose encoding {encoding:?} is not finite"));
    }
    let q = Quaternion::new(f64::from(qw), f64::from(qx), f64::from(qy), f64::from(qz));
    if q.norm() < 1e-6 {
        return Err(format!("pose encoding {encoding:?} has a zero quaternion"));
    }
    let half_pi = std::f32::consts::FRAC_PI_2;
    for fov in [fov_h, fov_w] {
        if !(fov > 0.0 && fov < 2.0 * half_pi) {
            return Err(format!(
                "pose encoding {encoding:?}: field of view {fov} rad is outside (0, pi)"
            ));
        }
    }
    let camera_from_first = Isometry3::from_parts(
        Translation3::new(f64::from(tx), f64::from(ty), f64::from(tz)),
        UnitQuaternion::from_quaternion(q),
    );
    let m = camera_from_first.inverse().to_homogeneous();
    let first_from_camera = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)] as f32));
    let (w, h) = (width as f32, height as f32);
    let intrinsics = PinholeIntrinsics {
        fx: w / 2.0 / (fov_w / 2.0).tan(),
        fy: h / 2.0 / (fov_h / 2.0).tan(),
        // VGGT's centre W/2 counts from the image's left edge; ours from the first pixel's centre.
        cx: w / 2.0 - 0.5,
        cy: h / 2.0 - 0.5,
    };
    Ok((first_from_camera, intrinsics))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn identity_encoding_is_the_first_camera_with_its_fov() {
        let fov = 2.0 * (0.5f32).atan(); // f = W / 2 / 0.5 = W
        let (pose, k) =
            decode_pose_encoding(&[0., 0., 0., 0., 0., 0., 1., fov, fov], 518, 392).unwrap();
        for (r, row) in pose.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                assert!((v - f32::from(u8::from(r == c))).abs() < 1e-6, "{pose:?}");
            }
        }
        assert!(
            (k.fx - 518.0).abs() < 1e-3 && (k.fy - 392.0).abs() < 1e-3,
            "{k:?}"
        );
        assert_eq!((k.cx, k.cy), (258.5, 195.5));
    }

    #[test]
    fn extrinsic_is_inverted_into_first_from_camera() {
        // 90 deg about z, unnormalised quaternion (VGGT's head does not normalise it).
        let s = std::f32::consts::FRAC_1_SQRT_2 * 2.0;
        let enc = [1.0, 2.0, 3.0, 0.0, 0.0, s, s, 1.0, 1.2];
        let (pose, _) = decode_pose_encoding(&enc, 64, 48).unwrap();
        // camera_from_first maps p to R p + t; the camera centre in the first frame is
        // -R^T t, with R = Rz(90): R^T t = (2, -1, 3).
        let centre = [pose[0][3], pose[1][3], pose[2][3]];
        for (got, want) in centre.iter().zip([-2.0, 1.0, -3.0]) {
            assert!((got - want).abs() < 1e-5, "{centre:?}");
        }
        // first_from_camera's rotation is R^T = Rz(-90): camera x maps to first -y.
        assert!(
            (pose[1][0] + 1.0).abs() < 1e-6 && pose[0][0].abs() < 1e-6,
            "{pose:?}"
        );
    }

    #[test]
    fn non_cameras_are_refused_with_the_reason() {
        let bad = [
            (vec![0.0; 8], "8 numbers"),
            (vec![0., 0., 0., 0., 0., 0., 0., 1., 1.], "zero quaternion"),
            (vec![0., 0., f32::NAN, 0., 0., 0., 1., 1., 1.], "not finite"),
            (vec![0., 0., 0., 0., 0., 0., 1., 0., 1.], "field of view"),
            (vec![0., 0., 0., 0., 0., 0., 1., 1., 3.2], "field of view"),
        ];
        for (enc, reason) in bad {
            let err = decode_pose_encoding(&enc, 10, 10).unwrap_err();
            assert!(err.contains(reason), "{enc:?}: {err}");
        }
    }
}
