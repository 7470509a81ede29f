#pragma once
// Parallel decimation, the way the published IDIM-LS identification of the EMPS benchmark does it
// (Janot, Gautier, Brunot 2019, Script_IDIM_LS.m): the measured force AND every column of the
// observation matrix, including nonlinear ones such as sign(qd), go through Matlab's decimate(x, r):
// an 8th-order Chebyshev type I low-pass (0.05 dB ripple, edge 0.8 x the new Nyquist frequency),
// zero-phase (filtfilt), then every r-th sample ending at the last one. The relative error is
// computed on these decimated rows. Sampling every r-th row without the filter keeps the force
// noise above the new Nyquist frequency in the error, and filtering only the force and the motion
// (not the sign column) mismatches the friction step; both are measurably worse (see
// docs/discovery/emps_preprocessing.md).
#include "../signal/decimate.hpp"

namespace pgnn::discovery {

// The filter design and decimation live in signal/decimate.hpp.
using signal::cheby1_lowpass;
using signal::diffcent;
using signal::matlab_decimate;
using signal::matlab_decimate_rows;
using signal::matlab_padlen;

}  // namespace pgnn::discovery
