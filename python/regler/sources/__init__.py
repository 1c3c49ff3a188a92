"""Vehicle motion from real sources, written as the vehicle CSV ``regler cue --vehicle`` reads
(``t_s, fx_m_s2, fy_m_s2, fz_m_s2, wx_rad_s, wy_rad_s, wz_rad_s``: an IMU's specific force,
gravity included, and angular velocity, vehicle frame x forward, y left, z up).

* :mod:`regler.sources.jsbsim` — a flight of JSBSim's Cessna 172 through a named manoeuvre
  (needs ``pip install jsbsim``).
* :mod:`regler.sources.ulog` — a PX4 flight log (ULog; needs ``pip install pyulog``).
* :mod:`regler.sources.sensorlog` — a phone's road drive (the CSV of the iOS app SensorLog),
  the car's axes found in the recording.
"""
