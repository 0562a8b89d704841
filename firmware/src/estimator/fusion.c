/* LIDAR / accelerometer height fusion, Eq. (13):
 *   z^ = z_L + sigma_L^2 / (sigma_acc^2 + sigma_L^2) (z_acc - z_L). */
#include "estimator/estimator.h"

float fusion_height(float z_l, float z_acc, float sigma2_lidar, float sigma2_acc)
{
    float w = sigma2_lidar / (sigma2_acc + sigma2_lidar);
    return z_l + w * (z_acc - z_l);
}
