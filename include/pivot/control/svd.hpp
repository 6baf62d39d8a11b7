#pragma once
/// @file
/// The SVDs of the controller's matrix types, compiled once. Eigen::JacobiSVD::compute of a fixed-maximum-size
/// matrix costs 10–20 s of compile time per type and translation unit (GCC 12, Eigen 3.4: mostly template
/// instantiation); these explicit instantiation declarations make every includer link to the one definition in
/// src/control/svd.cpp instead of instantiating it again. Include this header wherever one of these SVDs is used.

#include <pivot/control/rcm_jacobian.hpp>

#include <Eigen/SVD>

namespace pivot::control {

/// The 4-row block of the projected task (P J_t with the λ̇ column), 4 × (n + 1).
using ProjectedTaskJacobian = Eigen::Matrix<double, 4, Eigen::Dynamic, Eigen::ColMajor, 4, kMaxUnknowns>;

}  // namespace pivot::control

extern template Eigen::JacobiSVD<pivot::control::CompositeJacobian>&
Eigen::JacobiSVD<pivot::control::CompositeJacobian>::compute(const pivot::control::CompositeJacobian&, unsigned int);
extern template Eigen::JacobiSVD<pivot::control::RcmJacobian>&
Eigen::JacobiSVD<pivot::control::RcmJacobian>::compute(const pivot::control::RcmJacobian&, unsigned int);
extern template Eigen::JacobiSVD<pivot::control::ProjectedTaskJacobian>&
Eigen::JacobiSVD<pivot::control::ProjectedTaskJacobian>::compute(const pivot::control::ProjectedTaskJacobian&,
                                                                unsigned int);
