// The constraint solvers of the contact plant on its point contacts, compiled
// once (solvers.hpp; dsc_framework.simulation.native): ADMM's solve through
// the library's compiled one, Pinocchio's PGS instantiated here.
#define DSC_SOLVER_INSTANTIATE
#include "solvers.hpp"

DSC_SOLVER_ADMM {
  // The generic models of the last solve, reused (their storage) from one solve to the next.
  thread_local std::vector<pinocchio::ConstraintModel> generic_models;
  thread_local std::vector<pinocchio::ConstraintData> generic_datas;
  generic_models.assign(models.begin(), models.end());
  generic_datas.assign(datas.begin(), datas.end());
  return solveImpl(delassus, g, generic_models, generic_datas, settings, result);
}

DSC_SOLVER_PGS()
