// The one definition of the controller's SVDs (include/pivot/control/svd.hpp).
#include <pivot/control/svd.hpp>

template Eigen::JacobiSVD<pivot::control::CompositeJacobian>&
Eigen::JacobiSVD<pivot::control::CompositeJacobian>::compute(const pivot::control::CompositeJacobian&, unsigned int);
template Eigen::JacobiSVD<pivot::control::RcmJacobian>&
Eigen::JacobiSVD<pivot::control::RcmJacobian>::compute(const pivot::control::RcmJacobian&, unsigned int);
template Eigen::JacobiSVD<pivot::control::ProjectedTaskJacobian>&
Eigen::JacobiSVD<pivot::control::ProjectedTaskJacobian>::compute(const pivot::control::ProjectedTaskJacobian&,
                                                                unsigned int);
