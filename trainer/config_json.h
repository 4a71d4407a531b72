// Internal to the trainer: the training configuration as the JSON text a
// training-state file stores (trainer_config.cc writes and parses it,
// trainer_snapshot.cc embeds it). Not installed.
#ifndef SDDPG_TRAINER_CONFIG_JSON_H_
#define SDDPG_TRAINER_CONFIG_JSON_H_

#include <string>

#include "sddpg/base/status.h"
#include "sddpg/trainer/trainer_config.h"

namespace sddpg::trainer {

// Every field, as one compact JSON object (nlohmann::json::dump()).
std::string ConfigToJsonText(const TrainerConfig& c);
// Parses and validates; DataLoss or InvalidArgument prefixed with `source`.
StatusOr<TrainerConfig> ConfigFromJson(const std::string& text, const std::string& source);

}  // namespace sddpg::trainer

#endif  // SDDPG_TRAINER_CONFIG_JSON_H_
