// The constraint solvers of the contact plant (contact.hpp) on vectors of
// PointContactConstraintModel, as the pin wheel ships them compiled where it
// can (dsc_framework.simulation.native).
//
// The library (libpinocchio_default) has ADMM's solve on a dense Delassus
// operator compiled for the generic constraint model (the variant
// ConstraintModel, std::allocator); contact.hpp solves on aligned vectors of
// point contacts, which the headers would instantiate again in the unit that
// calls them (45 s and 1.2 GB of the compile). The explicit specialization
// below, declared before contact.hpp's class, makes that call copy the point
// contacts into generic models (each holds its point contact: the solver
// visits the same code) and run the compiled solve. PGS has no compiled
// counterpart on a dense operator: its solve is instantiated once, in its own
// unit (solvers.cpp, compiled in parallel with the others, with the ADMM
// specialization's body), and the explicit instantiation declaration keeps it
// out of every other unit.
// Our design choice: the compile's cost, against a copy of the few contact
// models per solve.
#pragma once

#include <pinocchio/algorithm/delassus-operator.hpp>
#include <pinocchio/algorithm/solvers/admm-solver.hpp>
#include <pinocchio/algorithm/solvers/pgs-solver.hpp>
#include <pinocchio/constraints.hpp>

#include <vector>

namespace dsc {
namespace solvers {

using PointContact = pinocchio::PointContactConstraintModel;
using PointData = pinocchio::PointContactConstraintData;
using PointContactAllocator = Eigen::aligned_allocator<PointContact>;
using PointDataAllocator = Eigen::aligned_allocator<PointData>;
using PointContacts = std::vector<PointContact, PointContactAllocator>;
using PointDatas = std::vector<PointData, PointDataAllocator>;

}  // namespace solvers
}  // namespace dsc

// ADMM's solve on a dense operator and point contacts: the point contacts
// copied into generic models, then the library's compiled solve (defined in
// solvers.cpp, so that no other unit instantiates the copy).
#define DSC_SOLVER_ADMM                                                                                         \
  template <>                                                                                                  \
  template <>                                                                                                  \
  bool pinocchio::ADMMConstraintSolverTpl<double, 0>::solveImpl<                                              \
      pinocchio::DelassusOperatorDense, Eigen::VectorXd, dsc::solvers::PointContact,                           \
      dsc::solvers::PointContactAllocator, dsc::solvers::PointData, dsc::solvers::PointDataAllocator>(         \
      pinocchio::DelassusOperatorBase<pinocchio::DelassusOperatorDense> & delassus,                            \
      const Eigen::MatrixBase<Eigen::VectorXd> &g, const dsc::solvers::PointContacts &models,                   \
      const dsc::solvers::PointDatas &datas, const pinocchio::ADMMSolverSettingsTpl<double> &settings,          \
      pinocchio::ADMMSolverResultTpl<double, 0> &result)

DSC_SOLVER_ADMM;

// PGS's solve on a dense operator and point contacts (instantiated in solvers.cpp).
#define DSC_SOLVER_PGS(prefix)                                                                                    \
  prefix template bool pinocchio::PGSConstraintSolverTpl<double, 0>::solveImpl<                                  \
      pinocchio::DelassusOperatorDense, Eigen::VectorXd, dsc::solvers::PointContact,                             \
      dsc::solvers::PointContactAllocator, dsc::solvers::PointData, dsc::solvers::PointDataAllocator>(           \
      pinocchio::DelassusOperatorBase<pinocchio::DelassusOperatorDense> &, const Eigen::MatrixBase<Eigen::VectorXd> &, \
      const dsc::solvers::PointContacts &, const dsc::solvers::PointDatas &,                                     \
      const pinocchio::PGSSolverSettingsTpl<double> &, pinocchio::PGSSolverResultTpl<double, 0> &);

#ifndef DSC_SOLVER_INSTANTIATE
DSC_SOLVER_PGS(extern)
#endif
