#pragma once
// Umbrella header: the whole pgnn library.
#include "error.hpp"
#include "types.hpp"
#include "version.hpp"
#include "metrics.hpp"
#include "rows.hpp"

#include "models/roll_axis_model.hpp"
#include "models/linear_axis_model.hpp"
#include "models/effects.hpp"
#include "models/effect_registry.hpp"
#include "models/augmented_model.hpp"

#include "input/relay.hpp"
#include "input/derivatives.hpp"
#include "input/standardizer.hpp"
#include "input/physics_guided_input.hpp"

#include "nn/tanh.hpp"
#include "nn/mlp.hpp"
#include "nn/fixed_mlp.hpp"
#include "nn/mlp_evaluator.hpp"
#include "nn/packed_dense.hpp"

#include "op/op_regularizer.hpp"
#include "fit/identifiability.hpp"
#include "fit/input_sign.hpp"
#include "fit/physical_fit.hpp"
#include "fit/position_unit.hpp"

#include "train/adam.hpp"
#include "train/split.hpp"
#include "train/pgnn_objective.hpp"
#include "train/trainer.hpp"

#include "feedforward/envelope.hpp"
#include "feedforward/pgnn_feedforward.hpp"
#include "realtime/triple_buffer.hpp"
#include "realtime/realtime_feedforward.hpp"

#include "io/json.hpp"
#include "io/csv.hpp"
#include "io/atomic_file.hpp"
#include "io/model_file.hpp"

#include "signal/butterworth.hpp"
