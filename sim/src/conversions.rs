//! Between the simulator's glam types and the geometry pipeline's nalgebra ones.

use glam::{Affine3A, DVec3, Mat4};
use nalgebra::{Isometry3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};

pub(crate) fn vector(v: DVec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A rigid `Affine3A` as an isometry (its rotation re-orthonormalised).
pub(crate) fn isometry(a: &Affine3A) -> Isometry3<f64> {
    let m = Mat4::from(*a).to_cols_array();
    let m = Matrix4::from_column_slice(&m.map(f64::from));
    let r = Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
    Isometry3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mat4(iso: &Isometry3<f64>) -> Mat4 {
        let m = iso.to_homogeneous().cast::<f32>();
        Mat4::from_cols_slice(m.as_slice())
    }

    #[test]
    fn affine_to_isometry_and_back() {
        let a = Affine3A::from_rotation_translation(
            glam::Quat::from_euler(glam::EulerRot::ZYX, 0.3, -0.2, 0.1),
            glam::Vec3::new(1.0, -2.0, 40.0),
        );
        let back = mat4(&isometry(&a));
        assert!(back.abs_diff_eq(Mat4::from(a), 1e-5), "{back:?}");
    }
}
