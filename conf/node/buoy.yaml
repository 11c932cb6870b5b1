# The solar marine buoy near Lorient (paper, Sections "Design of a piecewise reward function"
# and "Continuous reward function"); facts and sources in ../shared/modeling-facts.md, B.
kind: buoy
capacity_ah: 5.2             # paper (5200 mAh); 3.2 Ah in the second experiment
voltage_v: 11.1              # assumption: 3S Li-ion (2 x 2600 mAh or 1 x 3200 mAh cells in series)
initial_soc: 1.0             # assumption: deployed full
frequencies_per_h: [2, 5, 10, 24, 55]  # assumption: 2 to 55 measurements/h, roughly geometric
measurement_s: 65            # assumption: 5 s barometer start-up (61302V manual) + 60 s average
anemometer_w: 0.66           # Gill WindMaster, 55 mA at 12 V (manual 1561-PS-0001); HS: assumption
barometer_w: 0.084           # R.M. Young 61302L, 7 mA at 12 V (manual)
mcu_w: 0.132                 # Cortex-M4 running, 40 mA at 3.3 V (STM32F4-class datasheet)
radio_w: 0.080               # CC1000 TX at +10 dBm, 26.7 mA at 3 V (datasheet)
radio_tx_s: 1.0              # assumption: wake, send, acknowledge
sleep_w: 2.0e-5              # MCU standby + radio sleep, a few uA (datasheets)
beacon_w: 0.2125             # 1.7 W LED at 12.5 % duty: 500 ms every 4 s (paper), while dark
decision_period_min: 30      # paper: a new action every 30 min
days: 21                     # paper: 21 days (24 for Figure 8)
n_battery_bins: 8            # assumption: 12.5 % bins, edges on R6's bands (25/50/75 %)
latitude_deg: 47.75          # Lorient (paper: "near Lorient")
longitude_deg: -3.37         # Lorient
start_date: "2021-10-01"     # assumption: autumn, when the highest load exceeds the harvest
mounting: vertical_opposed   # assumption: two vertical panels back-to-back (east/west) on the mast
panel_peak_w: 10.0           # paper: 2 x 10 W
derate: 0.75                 # facts sheet: controller, temperature, soiling, mismatch
albedo: 0.08                 # sea surface (Payne 1972)
cloud_concentration: 2.0     # assumption: broad spread of daily sunshine fractions
cloud_ar1: 0.4               # facts sheet: day-to-day persistence near 0.4
beacon_elevation_deg: 0.0    # beacon on while the sun is below the horizon
cache_dir: ${paths.cache}/solar  # the clear-sky trace is computed once per scenario
