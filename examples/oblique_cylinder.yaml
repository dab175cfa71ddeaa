# Tilted duct: wall by normal illumination, the upper rim at constant tilt and yaw.
# Generated coordinates near Madrid; heights are above the take-off point.
id: oblique-cylinder-0001
description: 'Tilted duct: wall by normal illumination, the upper rim at constant tilt and yaw.'
takeoff:
  latitude_deg: 40.453
  longitude_deg: -3.727
  altitude_amsl_m: 655.0
landing:
  latitude_deg: 40.453
  longitude_deg: -3.727
  height_above_takeoff_m: 0.0
vehicle:
  id: dji-m210-1
  model: generic_quad_5kg
  safety_margin_m: 1.5
  min_height_above_takeoff_m: 2.0
  max_upward_tilt_deg: 30.0
  cruise_speed_m_s: 4.0
  vertical_speed_m_s: 2.0
  yaw_rate_deg_s: 45.0
  sensors:
  - id: rgb
    kind: optical
    tilt_min_deg: -90.0
    tilt_max_deg: 30.0
    horizontal_fov_deg: 70.0
    vertical_fov_deg: 50.0
obstacles: []
no_fly_volumes: []
inspections:
- id: duct
  shape:
    kind: cylinder
    bottom_center:
      latitude_deg: 40.45336022
      longitude_deg: -3.726882112
      height_above_takeoff_m: 5.0
    top_center:
      latitude_deg: 40.453414252
      longitude_deg: -3.726764224
      height_above_takeoff_m: 20.0
    radius_m: 1.5
  standoff:
    min_m: 4.0
    max_m: 6.0
  strategy:
    kind: normal
  processes:
  - id: duct-rgb
    sensor_id: rgb
    measurement_duration_s: 1.0
    measurement_period_s: 0.5
    linear_sampling_distance_m: 1.5
    angular_sampling_distance_deg: 30.0
    subfigures:
    - wall
    - top_base
- id: duct-rim
  shape:
    kind: truncated_cylinder
    bottom_center:
      latitude_deg: 40.453360219
      longitude_deg: -3.726587393
      height_above_takeoff_m: 5.0
    top_center:
      latitude_deg: 40.453414251
      longitude_deg: -3.726469505
      height_above_takeoff_m: 20.0
    radius_m: 1.5
    bottom_plane:
      point:
        latitude_deg: 40.453365622
        longitude_deg: -3.726575604
        height_above_takeoff_m: 6.5
      normal_enu:
      - 0.0
      - 0.0
      - 1.0
    top_plane:
      point:
        latitude_deg: 40.453408848
        longitude_deg: -3.726481293
        height_above_takeoff_m: 18.5
      normal_enu:
      - 0.0
      - 0.0
      - 1.0
  standoff:
    min_m: 6.0
    max_m: 8.0
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: -30.0
    yaw_deg: 240.0
  processes:
  - id: rim-rgb
    sensor_id: rgb
    measurement_duration_s: 1.0
    measurement_period_s: 1.0
    linear_sampling_distance_m: 2.0
    angular_sampling_distance_deg: 20.0
    subfigures:
    - top_circumference
visit_order: pattern
