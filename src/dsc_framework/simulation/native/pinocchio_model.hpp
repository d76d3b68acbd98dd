// Pinocchio's model and data, by the headers the installed release has
// (Pinocchio 3: multibody/model.hpp and data.hpp; Pinocchio 4: multibody.hpp).
// Included by every unit and header of the native module that needs them
// (our design choice: the test for the release in one place).
#pragma once

#if __has_include(<pinocchio/multibody/model.hpp>)
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#else
#include <pinocchio/multibody.hpp>
#endif
