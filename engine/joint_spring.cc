#include "engine/joint_spring.h"

namespace springbok::engine {

void JointSpringTable::Set(double stiffness, double q_min, double q_max,
                           const std::array<Node, kNumNodes>& nodes) {
  const double h = (q_max - q_min) / kNumSegments;
  for (int i = 0; i < kNumSegments; ++i) {
    // Node values scaled to the unit segment t in [0, 1]: y, h y', h^2 y''.
    const Node& n0 = nodes[i];
    const Node& n1 = nodes[i + 1];
    const double y0 = n0.dl, dy0 = h * n0.dl_dq, d2y0 = h * h * n0.d2l_dq2;
    const double y1 = n1.dl, dy1 = h * n1.dl_dq, d2y1 = h * h * n1.d2l_dq2;
    // Quintic Hermite: P(t) = sum c_j t^j with P, P', P'' given at t = 0 and t = 1.
    std::array<double, 6>& c = coeffs_[i];
    c[0] = y0;
    c[1] = dy0;
    c[2] = 0.5 * d2y0;
    const double r0 = y1 - c[0] - c[1] - c[2];  // P(1) - (c0 + c1 + c2)
    const double r1 = dy1 - c[1] - 2.0 * c[2];  // P'(1) - (c1 + 2 c2)
    const double r2 = d2y1 - 2.0 * c[2];        // P''(1) - 2 c2
    c[3] = 10.0 * r0 - 4.0 * r1 + 0.5 * r2;
    c[4] = -15.0 * r0 + 7.0 * r1 - r2;
    c[5] = 6.0 * r0 - 3.0 * r1 + 0.5 * r2;
  }
  stiffness_ = stiffness;
  q_min_ = q_min;
  q_max_ = q_max;
  inv_h_ = 1.0 / h;
}

}  // namespace springbok::engine
