#pragma once
// Every physics module the build knows, in the order a model installs them (their stages run
// in that order where they write the same field: the fluid's force on a particle, then the
// interface's, then the solid's). A new module is one line here (docs/adding-a-module.md).

#include "biosph/physics/fluid_module.hpp"
#include "biosph/physics/interface_module.hpp"
#include "biosph/physics/module.hpp"
#include "biosph/physics/nutrient_module.hpp"
#include "biosph/physics/solid_module.hpp"

namespace biosph::physics {

using Modules = ModuleSet<FluidModule, InterfaceModule, SolidModule, NutrientModule>;

} // namespace biosph::physics
