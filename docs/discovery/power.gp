set terminal pngcairo size 900,600
set output 'docs/discovery/power.png'
set datafile separator ','
set xlabel 'effect RMS / noise std'
set ylabel 'named correctly'
set yrange [0:1.05]
set key outside right
set title 'Discovery power (false-alarm rate 0, CP95 bound 0.014867)'
plot 'docs/discovery/detection_rates.csv' using (strcol(1) eq 'coulomb_friction' ? $2 : 1/0):3 with linespoints title 'coulomb_friction', 'docs/discovery/detection_rates.csv' using (strcol(1) eq 'stribeck_friction' ? $2 : 1/0):3 with linespoints title 'stribeck_friction', 'docs/discovery/detection_rates.csv' using (strcol(1) eq 'asymmetric_friction' ? $2 : 1/0):3 with linespoints title 'asymmetric_friction', 'docs/discovery/detection_rates.csv' using (strcol(1) eq 'configuration_dependent_friction' ? $2 : 1/0):3 with linespoints title 'configuration_dependent_friction', 'docs/discovery/detection_rates.csv' using (strcol(1) eq 'one_sided_spring' ? $2 : 1/0):3 with linespoints title 'one_sided_spring', 'docs/discovery/detection_rates.csv' using (strcol(1) eq 'position_ripple' ? $2 : 1/0):3 with linespoints title 'position_ripple', 'docs/discovery/detection_rates.csv' using (strcol(1) eq 'offset' ? $2 : 1/0):3 with linespoints title 'offset', 'docs/discovery/detection_rates.csv' using (strcol(1) eq 'configuration_dependent_inertia' ? $2 : 1/0):3 with linespoints title 'configuration_dependent_inertia', 'docs/discovery/detection_rates.csv' using (strcol(1) eq 'hysteresis' ? $2 : 1/0):3 with linespoints title 'hysteresis', 0 with lines dashtype 2 lc 'black' title 'false alarms'
