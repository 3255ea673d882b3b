// The automatic choice as JSON (nlohmann), for the tool and the tests; library users
// who do not build against nlohmann take to_json_text (hybridmodal/auto_settings.hpp).
#pragma once
#include <nlohmann/json.hpp>

#include "hybridmodal/auto_settings.hpp"

namespace hm::eval {

nlohmann::json to_json(const AutoChoice& c);

}  // namespace hm::eval
