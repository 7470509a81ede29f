// pgnn::signal: Butterworth design against scipy.signal.butter, frequency response, zero-phase
// filtfilt against scipy.signal.sosfiltfilt, finite differences, decimation, input validation.
// Reference values were computed with scipy 1.10.1 (numpy 1.24).
#include <pgnn/signal/butterworth.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <string>
#include <vector>

using namespace pgnn::signal;

namespace {

const double pi = 3.14159265358979323846;

struct BaRef {
  int order;
  double wn;  // fc / (fs/2)
  std::vector<double> b, a;
};

void check_tf(const BaRef& r, double tol, double abs_tol) {
  // Any fs: only fc/fs matters.
  const double fs = 1000.0;
  const TransferFunction tf = to_transfer_function(butter_lowpass(r.order, r.wn * fs / 2, fs));
  REQUIRE(tf.b.size() == r.b.size());
  REQUIRE(tf.a.size() == r.a.size());
  for (std::size_t i = 0; i < r.b.size(); ++i) {
    INFO("order " << r.order << " Wn " << r.wn << " b[" << i << "]");
    CHECK(tf.b[i] == Approx(r.b[i]).epsilon(tol).margin(abs_tol));
  }
  for (std::size_t i = 0; i < r.a.size(); ++i) {
    INFO("order " << r.order << " Wn " << r.wn << " a[" << i << "]");
    CHECK(tf.a[i] == Approx(r.a[i]).epsilon(tol).margin(abs_tol));
  }
}

std::vector<double> test_signal() {
  std::vector<double> x;
  for (int k = 0; k < 100; ++k) x.push_back(std::sin(0.05 * k) + 0.3 * std::cos(0.4 * k + 1.0) + 0.001 * k * k);
  return x;
}

template <class F>
std::string message_of(F&& f) {
  try {
    f();
  } catch (const pgnn::Error& e) {
    return e.what();
  }
  return "no exception";
}

}  // namespace

TEST_CASE("butter_lowpass matches scipy.signal.butter (8 decimals)", "[butterworth]") {
  check_tf({4,
            0.2,
            {0.00482434, 0.01929737, 0.02894606, 0.01929737, 0.00482434},
            {1, -2.36951301, 2.31398841, -1.05466541, 0.18737949}},
           0, 1e-8);
  check_tf({2, 0.1, {0.02008337, 0.04016673, 0.02008337}, {1, -1.56101808, 0.64135154}}, 0, 1e-8);
}

TEST_CASE("butter_lowpass matches scipy.signal.butter (full precision)", "[butterworth]") {
  const std::vector<BaRef> refs = {
      {4,
       0.2,
       {0.00482434335771623, 0.01929737343086492, 0.02894606014629739, 0.01929737343086492, 0.00482434335771623},
       {1.0, -2.3695130071820376, 2.31398841441588, -1.0546654058785676, 0.18737949236818488}},
      {2, 0.1, {0.02008336556421124, 0.04016673112842247, 0.02008336556421124}, {1.0, -1.5610180758007182, 0.6413515380575631}},
      {1, 0.3, {0.33754015188354686, 0.33754015188354686}, {1.0, -0.32491969623290634}},
      {3,
       0.05,
       {0.00041654613907575, 0.00124963841722724, 0.00124963841722724, 0.00041654613907575},
       {1.0, -2.686157396548143, 2.4196551109664717, -0.7301653453057226}},
      {5,
       0.6,
       {0.10837370258747994, 0.5418685129373997, 1.0837370258747994, 1.0837370258747994, 0.5418685129373997, 0.10837370258747994},
       {1.0, 0.9853252392792378, 0.9738493318367639, 0.38635655864844864, 0.11116384057834201, 0.01126351245656587}},
      {8,
       0.02,
       {8.0982597867477046e-13, 6.4786078293981637e-12, 2.2675127402893573e-11, 4.5350254805787145e-11, 5.6687818507233931e-11,
        4.5350254805787145e-11, 2.2675127402893573e-11, 6.4786078293981637e-12, 8.0982597867477046e-13},
       {1.0, -7.677940205392836, 25.797219528171233, -49.541225637787534, 59.47613197003972, -45.70873447791669,
        21.960120132116103, -6.0301722352443194, 0.7246009262216517}},
  };
  for (const auto& r : refs) check_tf(r, 1e-11, 0);
}

TEST_CASE("butter_lowpass sections: unit DC gain, poles inside the unit circle", "[butterworth]") {
  for (int order = 1; order <= 8; ++order) {
    const SosFilter f = butter_lowpass(order, 37.0, 1000.0);
    CHECK(f.order == order);
    CHECK(f.sections.size() == static_cast<std::size_t>((order + 1) / 2));
    double prev = -1;
    for (const Section& s : f.sections) {
      CHECK(s.a[0] == 1.0);
      CHECK((s.b[0] + s.b[1] + s.b[2]) / (1 + s.a[1] + s.a[2]) == Approx(1.0).epsilon(1e-13));
      CHECK(std::abs(s.a[2]) < 1.0);
      CHECK(std::abs(s.a[2]) >= prev);  // increasing pole radius
      prev = std::abs(s.a[2]);
    }
    CHECK(default_padlen(f) == static_cast<std::size_t>(3 * (order + 1)));
  }
}

TEST_CASE("frequency response: 1 at DC, 1/sqrt(2) at fc, monotone, 0 at Nyquist", "[butterworth]") {
  const double fs = 500.0;
  for (int order = 1; order <= 8; ++order) {
    for (double fc : {1.0, 20.0, 100.0, 240.0}) {
      INFO("order " << order << " fc " << fc);
      const SosFilter f = butter_lowpass(order, fc, fs);
      // Rounded direct-form coefficients put the DC gain off by ~eps/(fc/fs)^2 (scipy alike:
      // 1.2e-12 for order 5 at fc/fs = 0.002).
      CHECK(std::abs(frequency_response(f, 0.0, fs)) == Approx(1.0).epsilon(1e-11));
      CHECK(std::abs(frequency_response(f, fc, fs)) == Approx(1.0 / std::sqrt(2.0)).epsilon(1e-10));
      // filtfilt applies |H|^2: -6 dB at fc.
      CHECK(std::norm(frequency_response(f, fc, fs)) == Approx(0.5).epsilon(1e-10));
      CHECK(std::abs(frequency_response(f, fs / 2, fs)) < 1e-10);
      double prev = 2.0;
      for (int i = 0; i <= 200; ++i) {
        const double m = std::abs(frequency_response(f, fs / 2 * i / 200.0, fs));
        CHECK(m <= prev + 1e-12);
        prev = m;
      }
      // Butterworth magnitude 1/sqrt(1 + (tan(pi f/fs)/tan(pi fc/fs))^(2n)) at some f.
      const double fx = 0.7 * fc;
      const double r = std::tan(pi * fx / fs) / std::tan(pi * fc / fs);
      CHECK(std::abs(frequency_response(f, fx, fs)) == Approx(1 / std::sqrt(1 + std::pow(r, 2 * order))).epsilon(1e-10));
    }
  }
}

TEST_CASE("filtfilt matches scipy.signal.sosfiltfilt", "[butterworth]") {
  const std::vector<double> x = test_signal();
  const std::vector<std::size_t> idx = {0, 1, 2, 50, 97, 98, 99};
  // sosfiltfilt(butter(4, 0.2, output='sos'), x) and butter(3, 0.1).
  const std::vector<double> ref4 = {0.16277855999423893, 0.08343423123551319, 0.01556155270358874, 2.937839344614157,
                                    8.321217738619742,   8.426468567703775,   8.533169066551938};
  const std::vector<double> ref3 = {0.16332952139391957, 0.1522411003232883, 0.14657778148717165, 3.068056382289343,
                                    8.387661257334535,   8.517401669200755,  8.637263321021349};
  const auto y4 = filtfilt(butter_lowpass(4, 0.2 * 50, 100.0), x);
  const auto y3 = filtfilt(butter_lowpass(3, 0.1 * 50, 100.0), x);
  REQUIRE(y4.size() == x.size());
  for (std::size_t k = 0; k < idx.size(); ++k) {
    INFO("sample " << idx[k]);
    CHECK(y4[idx[k]] == Approx(ref4[k]).margin(1e-12));
    CHECK(y3[idx[k]] == Approx(ref3[k]).margin(1e-12));
  }
}

TEST_CASE("filtfilt: constant is preserved, sinusoid below fc has no lag, -6 dB at fc", "[butterworth]") {
  const double fs = 1000.0;
  const SosFilter f = butter_lowpass(4, 50.0, fs);
  const std::vector<double> c(300, 3.25);
  for (double v : filtfilt(f, c)) CHECK(v == Approx(3.25).epsilon(1e-13));

  // 2 Hz through a 50 Hz filter: returned unchanged and without lag (1 sample of lag would be an
  // error of 2*pi*2/1000 = 0.0126). The causal filter lags by several samples.
  std::vector<double> x(2000);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = std::sin(2 * pi * 2.0 * static_cast<double>(i) / fs + 0.3);
  const auto y = filtfilt(f, x);
  const auto yc = sosfilt(f, x);
  double err = 0, err_causal = 0, err_edges = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double e = std::abs(y[i] - x[i]);
    if (i >= 100 && i + 100 < x.size()) {
      err = std::max(err, e);
      err_causal = std::max(err_causal, std::abs(yc[i] - x[i]));
    } else {
      err_edges = std::max(err_edges, e);
    }
  }
  INFO("interior error " << err << ", causal " << err_causal << ", edges " << err_edges);
  CHECK(err < 1e-3);
  CHECK(err_edges < 1e-2);  // odd extension + steady-state start: no big edge transient
  CHECK(err_causal > 0.05);

  // At fc the amplitude is |H(fc)|^2 = 1/2, still without phase shift.
  std::vector<double> s(4000);
  for (std::size_t i = 0; i < s.size(); ++i) s[i] = std::sin(2 * pi * 50.0 * static_cast<double>(i) / fs);
  const auto ys = filtfilt(f, s);
  double e_half = 0;
  for (std::size_t i = 500; i + 500 < s.size(); ++i) e_half = std::max(e_half, std::abs(ys[i] - 0.5 * s[i]));
  CHECK(e_half < 1e-3);
}

TEST_CASE("filtfilt: float samples, padding and length errors", "[butterworth]") {
  const SosFilter f = butter_lowpass(4, 10.0, 100.0);
  const std::vector<double> xd = test_signal();
  const std::vector<float> xf(xd.begin(), xd.end());
  const auto yd = filtfilt(f, xd);
  const auto yf = filtfilt(f, xf);
  for (std::size_t i = 0; i < yd.size(); ++i) CHECK(yf[i] == Approx(yd[i]).margin(1e-4));

  // Order 4: padlen 15, at least 16 samples.
  CHECK_NOTHROW(filtfilt(f, std::vector<double>(16, 1.0)));
  const std::string msg = message_of([&] { filtfilt(f, std::vector<double>(15, 1.0)); });
  CHECK(msg.find("15 samples") != std::string::npos);
  CHECK(msg.find("at least 16") != std::string::npos);
  CHECK_THROWS_AS(filtfilt(f, std::vector<double>{}), pgnn::Error);
  // Explicit padlen.
  CHECK_NOTHROW(filtfilt(f, std::vector<double>(5, 1.0), 0));
  CHECK_THROWS_AS(filtfilt(f, std::vector<double>(5, 1.0), 5), pgnn::Error);
  CHECK_THROWS_AS(filtfilt(SosFilter{}, xd), pgnn::Error);
}

TEST_CASE("butter_lowpass validates order, fc and fs", "[butterworth]") {
  CHECK(message_of([] { butter_lowpass(0, 10, 100); }).find("order") != std::string::npos);
  CHECK(message_of([] { butter_lowpass(9, 10, 100); }).find("order") != std::string::npos);
  CHECK(message_of([] { butter_lowpass(4, 50, 100); }).find("fc") != std::string::npos);
  CHECK(message_of([] { butter_lowpass(4, 0, 100); }).find("fc") != std::string::npos);
  CHECK(message_of([] { butter_lowpass(4, -1, 100); }).find("fc") != std::string::npos);
  CHECK(message_of([] { butter_lowpass(4, std::nan(""), 100); }).find("fc") != std::string::npos);
  CHECK(message_of([] { butter_lowpass(4, 10, 0); }).find("fs") != std::string::npos);
  CHECK(message_of([] { butter_lowpass(4, 10, INFINITY); }).find("fs") != std::string::npos);
  CHECK(message_of([] { butter_lowpass(4, 60, 100); }).find("fs/2 = 50") != std::string::npos);
  CHECK_NOTHROW(butter_lowpass(8, 49.999, 100));
}

TEST_CASE("central_difference and second_difference are exact for polynomials", "[butterworth]") {
  const double dt = 1e-3;
  const std::size_t n = 500;
  std::vector<double> q2(n), q3(n);
  auto t = [&](std::size_t i) { return 0.3 + dt * static_cast<double>(i); };
  for (std::size_t i = 0; i < n; ++i) {
    q2[i] = 1.5 * t(i) * t(i) - 2 * t(i) + 0.7;
    q3[i] = 2 * t(i) * t(i) * t(i) - t(i) * t(i) + 3 * t(i) - 1;
  }
  // Rounding scale: eps * |x| / dt for the first and / dt^2 for the second difference.
  const auto d2 = central_difference(q2, dt);
  for (std::size_t i = 0; i < n; ++i) CHECK(d2[i] == Approx(3 * t(i) - 2).margin(1e-10));
  const auto d3 = central_difference(q3, dt);
  for (std::size_t i = 1; i + 1 < n; ++i)  // central: error dt^2/6 * x''' = 2e-6 for a cubic
    CHECK(d3[i] == Approx(6 * t(i) * t(i) - 2 * t(i) + 3 + dt * dt * 2).margin(1e-10));
  const auto dd3 = second_difference(q3, dt);
  for (std::size_t i = 0; i < n; ++i) CHECK(dd3[i] == Approx(12 * t(i) - 2).margin(1e-6));

  CHECK_THROWS_AS(central_difference(std::vector<double>{1, 2}, dt), pgnn::Error);
  CHECK_THROWS_AS(second_difference(std::vector<double>{1, 2, 3}, dt), pgnn::Error);
  CHECK(message_of([&] { central_difference(q2, 0.0); }).find("dt") != std::string::npos);
  CHECK(message_of([&] { second_difference(q2, -1.0); }).find("dt") != std::string::npos);
  CHECK(central_difference(std::vector<float>{0, 1, 4, 9}, 1.0) == std::vector<float>{0, 2, 4, 6});
}

TEST_CASE("decimate keeps every factor-th sample", "[butterworth]") {
  const std::vector<int> x = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
  CHECK(decimate(x, 3) == std::vector<int>{0, 3, 6, 9});
  CHECK(decimate(x, 4) == std::vector<int>{0, 4, 8});
  CHECK(decimate(x, 1) == x);
  CHECK(decimate(x, 20) == std::vector<int>{0});
  CHECK(decimate(std::vector<int>{}, 2).empty());
  CHECK(message_of([&] { decimate(x, 0); }).find("factor") != std::string::npos);
}
