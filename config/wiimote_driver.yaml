# Parameters of the wiimote_driver node (ROS 2 layout). Defaults are the node's own;
# this file documents them and holds each site's remote for the hidapi backend.
# Units in the names: _s seconds. Find your remotes' ids with `sparsemocap wiimote scan`.
/**/wiimote_driver:
  ros__parameters:
    backend: virtual          # hidapi (a paired Wii Remote) or virtual (a mocap trial through a simulated remote)
    device: ""                # hidapi: path, serial or Bluetooth address; "" = the paired remote at this site's index
    site: right_wrist         # left_wrist, right_wrist, left_ankle, right_ankle (sets the LED: 1, 2, 3, 4)
    trial: "02_02"            # virtual: CMU trial id (quoted: 02_02 unquoted is a YAML number), or "still"
    seed: 0                   # virtual: seed of this set of remotes; the device seed is seed * 4 + site index
    faults: ""                # virtual: fault switches as YAML, e.g. "{drop_prob: 0.01, disconnect_at: 5.0}"
    paced: true               # virtual: real time; false streams as fast as it is read
    rest_s: 3.0               # virtual: lying still before the trial (lets the calibrator measure the bias)
    loop: true                # virtual: replay the trial when it ends
    buttons: ""               # virtual: scripted presses, e.g. "[[10.0, A+B, 2.5]]"
    sensors_config: ""        # virtual: sensor sites and device model file ("" = config/sensors.yaml)
    leds: 0                   # LED bits (bit 0 = LED 1); 0 = by site
    max_reports_per_tick: 50  # reports read per poll at most
    poll_period_s: 0.005      # device poll period
    status_period_s: 1.0      # status republished this often (and on every change)
    battery_period_s: 10.0    # battery status requests while streaming
    backoff_initial_s: 0.2    # first reconnection delay; doubles per failure
    backoff_max_s: 5.0        # longest reconnection delay
    silence_timeout_s: 0.5    # no data reports this long: status warns, the report mode is re-sent (then at most every 2 s)

# hidapi: one remote per site (Bluetooth addresses as `wiimote scan` prints them).
/left_wrist/wiimote_driver:
  ros__parameters: {device: ""}
/right_wrist/wiimote_driver:
  ros__parameters: {device: ""}
/left_ankle/wiimote_driver:
  ros__parameters: {device: ""}
/right_ankle/wiimote_driver:
  ros__parameters: {device: ""}
