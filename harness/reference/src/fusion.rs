//! Mirrors `firmware/src/estimator/fusion.c`: Eq. (13).

/// `fusion_height`: ẑ = z_L + σ_L²/(σ_acc² + σ_L²)·(z_acc − z_L).
pub fn fusion_height(z_l: f32, z_acc: f32, sigma2_lidar: f32, sigma2_acc: f32) -> f32 {
    let w = sigma2_lidar / (sigma2_acc + sigma2_lidar);
    z_l + w * (z_acc - z_l)
}
