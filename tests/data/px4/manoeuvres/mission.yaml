# PX4 golden manoeuvres (bench/px4_golden.py --mission bench/missions/px4_manoeuvres.yaml): one short
# flight holding each manoeuvre PX4 flies apart from the others, for tests/data/px4/manoeuvres.
# Plan frame: east/north/up metres from the take-off. The planner makes of it:
#   take-off   climb 20 m at the take-off point (NAV_TAKEOFF), then a 6 m leg north to a hold;
#   30 m leg   east at 20 m, from rest to rest;
#   corners    round a 16 x 14 m block in the way: two vias flown through (about 49 degrees each), 30 m;
#   yaw turn   135 degrees during a 1 m leg;
#   vertical   a 12 m descent;
#   holds      a 3 s capture (3 photos) at each of the five inspection waypoints;
#   landing    8 m, the last metre at PX4's crawl speed.
# Each inspection is a point looked at from 6 m with a fixed tilt and yaw (constant_tilt_yaw), so the
# waypoints fall where the list above says.
id: px4-manoeuvres
description: 'PX4 golden manoeuvres: take-off, a 30 m leg, a corner, a yaw turn, a vertical leg, holds, a landing.'
takeoff:
  latitude_deg: 40.453
  longitude_deg: -3.727
  altitude_amsl_m: 655.0
landing:
  latitude_deg: 40.453324197
  longitude_deg: -3.726634548
  height_above_takeoff_m: 0.0
vehicle:
  id: '1'
  model: px4_sih_quadx
  safety_margin_m: 1.5
  min_height_above_takeoff_m: 2.0
  max_upward_tilt_deg: 30.0
  cruise_speed_m_s: 5.0
  vertical_speed_m_s: 3.0
  yaw_rate_deg_s: 45.0
  sensors:
  - id: rgb
    kind: optical
    tilt_min_deg: -90.0
    tilt_max_deg: 30.0
    horizontal_fov_deg: 70.0
    vertical_fov_deg: 50.0
obstacles:
- id: wall
  shape:
    kind: prism
    base_vertices:
    - latitude_deg: 40.453126077
      longitude_deg: -3.72671707
      height_above_takeoff_m: 0.0
    - latitude_deg: 40.453126076
      longitude_deg: -3.726528451
      height_above_takeoff_m: 0.0
    - latitude_deg: 40.453252153
      longitude_deg: -3.72652845
      height_above_takeoff_m: 0.0
    - latitude_deg: 40.453252153
      longitude_deg: -3.72671707
      height_above_takeoff_m: 0.0
    top_offset_enu_m:
    - 0.0
    - 0.0
    - 40.0
inspections:
- id: after-takeoff
  shape:
    kind: point
    position:
      latitude_deg: 40.453054033
      longitude_deg: -3.727
      height_above_takeoff_m: 14.0
  standoff:
    min_m: 5.5
    max_m: 6.5
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: -90.0
    yaw_deg: 0.0
  processes:
  - id: after-takeoff-rgb
    sensor_id: rgb
    measurement_duration_s: 3.0
    measurement_period_s: 1.0
- id: east-30m
  shape:
    kind: point
    position:
      latitude_deg: 40.453054032
      longitude_deg: -3.726646338
      height_above_takeoff_m: 14.0
  standoff:
    min_m: 5.5
    max_m: 6.5
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: -90.0
    yaw_deg: 0.0
  processes:
  - id: east-30m-rgb
    sensor_id: rgb
    measurement_duration_s: 3.0
    measurement_period_s: 1.0
- id: round-the-wall
  shape:
    kind: point
    position:
      latitude_deg: 40.45337823
      longitude_deg: -3.726646337
      height_above_takeoff_m: 20.0
  standoff:
    min_m: 5.5
    max_m: 6.5
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: 0.0
    yaw_deg: 0.0
  processes:
  - id: round-the-wall-rgb
    sensor_id: rgb
    measurement_duration_s: 3.0
    measurement_period_s: 1.0
- id: yaw-turn
  shape:
    kind: point
    position:
      latitude_deg: 40.45328599
      longitude_deg: -3.726584533
      height_above_takeoff_m: 20.0
  standoff:
    min_m: 5.5
    max_m: 6.5
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: 0.0
    yaw_deg: 135.0
  processes:
  - id: yaw-turn-rgb
    sensor_id: rgb
    measurement_duration_s: 3.0
    measurement_period_s: 1.0
- id: descent
  shape:
    kind: point
    position:
      latitude_deg: 40.45328599
      longitude_deg: -3.726584533
      height_above_takeoff_m: 8.0
  standoff:
    min_m: 5.5
    max_m: 6.5
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: 0.0
    yaw_deg: 135.0
  processes:
  - id: descent-rgb
    sensor_id: rgb
    measurement_duration_s: 3.0
    measurement_period_s: 1.0

