// hybridmodal — umbrella header.
#pragma once
#include "hybridmodal/bake.hpp"
#include "hybridmodal/backend.hpp"
#include "hybridmodal/cpu_backend.hpp"
#include "hybridmodal/mesh.hpp"
#include "hybridmodal/model.hpp"
#include "hybridmodal/scene.hpp"
#include "hybridmodal/status.hpp"
#include "hybridmodal/warping.hpp"
#include "hybridmodal/world.hpp"
