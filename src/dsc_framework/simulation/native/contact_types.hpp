// The contact plant's constants and what its steps leave (contact.hpp's
// ContactStep; dsc_framework.simulation.native): plain Eigen, so that the unit
// binding them to Python (contact_plant.cpp) compiles without Pinocchio's
// algorithms (our design choice: the compile's time and memory).
#pragma once

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <cstddef>
#include <vector>

namespace dsc {

using Vec = Eigen::VectorXd;
using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using JointIndex = std::size_t;  // pinocchio::JointIndex (checked in contact.hpp)
using FrameIndex = std::size_t;  // pinocchio::FrameIndex

// A contact's states, the indices of dsc_framework.physics.contact.STATES.
enum ContactState { STATE_STICK = 0, STATE_SLIP = 1, STATE_OPEN = 2, STATE_LOST = 3 };

// The constants of ContactPlant (dsc_framework.physics.contact.ContactParameters).
struct ContactConstants {
  int nq_robot = 0, nv_robot = 0;
  JointIndex box_joint = 0;
  std::array<JointIndex, 2> tip_joints{};
  std::array<FrameIndex, 2> tip_frames{};
  std::array<Mat3, 2> face_R;       // face frames in the box's frame (z: the outward normal)
  std::vector<Vec2> offsets;        // the patch's points in the face plane [m]
  std::vector<Vec3> support_points; // the support's points on the box (its bottom face's corners) [m]
  double support_mu = 1e-3;         // SUPPORT_MU
  double carried_weight = 0.0;      // the weight across the normal the tips must carry [N]
  Vec3 size = Vec3::Ones();         // the box's extent along its axes [m]
  double mu = 0.5, baumgarte = 0.2, correction_speed = 0.01, step = 1e-4;
  int stick_steps = 1;              // steps of `step` in a step taken while both contacts stick
  Vec damping;                      // B for the whole system (zeros on the box)
  std::vector<int> solvers;         // the order tried: 0 ADMM, 1 PGS
  double tolerance = 1e-7;
  int max_iterations = 1000, max_unconverged = 20;
  double grasp_start = INFINITY, release_window = 0.05;
  bool has_twist = false;
  Eigen::Matrix<double, 6, 1> initial_twist = Eigen::Matrix<double, 6, 1>::Zero();
  double stick_speed = 1e-6, cone_edge = 0.99;  // STICK_SPEED, CONE_EDGE
};

// What one step leaves for the period's record (ContactPlant._substep's return).
struct StepOutputs {
  Eigen::Vector2d normal = Eigen::Vector2d::Zero(), slip = Eigen::Vector2d::Zero(), gaps = Eigen::Vector2d::Zero();
  double support_force = 0.0;
  Eigen::Matrix<double, 2, 3> tangential = Eigen::Matrix<double, 2, 3>::Zero();
  std::array<bool, 2> sliding{{false, false}}, lost{{false, false}};
};

// The solves of one control period (SolveStats).
struct SolveStats {
  int iterations = 0;
  double residual = 0.0;
  int unconverged = 0;
  int steps = 0;    // the plant steps taken
  int retaken = 0;  // the stick steps retaken at the step
};

// The solver ran out of steps in a row without converging (the PhysicsError of ImpulseSolver).
struct ContactUnconverged {
  double time, residual;
  int streak;
};

}  // namespace dsc
