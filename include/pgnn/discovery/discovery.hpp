#pragma once
// Model-discrepancy discovery: localise the gap, name the missing effect, add it, refit.
#include "candidates.hpp"
#include "closed_loop.hpp"
#include "discover.hpp"
#include "explain.hpp"
#include "library_gap.hpp"
#include "localisation.hpp"
#include "naming.hpp"
#include "plausibility.hpp"
#include "scenarios.hpp"
#include "synthetic.hpp"
