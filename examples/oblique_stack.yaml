# Genuinely oblique solids (bases not perpendicular to the axis): a leaning stack by normal
# illumination, an oblique hopper cone at constant tilt with normal yaw, a truncated leaning pipe at
# constant tilt and yaw, and a leaning mast as an obstacle.
# Generated coordinates near Madrid; heights are above the take-off point.
id: oblique-stack-0001
description: Leaning chimney stack with level bases, an oblique hopper cone under a silo and a leaning
  pipe cut by level planes, beside a leaning mast.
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
obstacles:
- id: leaning-mast
  shape:
    kind: cylinder
    bottom_center:
      latitude_deg: 40.453675412
      longitude_deg: -3.727058944
      height_above_takeoff_m: 0.0
    top_center:
      latitude_deg: 40.453675412
      longitude_deg: -3.727011789
      height_above_takeoff_m: 14.0
    radius_m: 0.6
    base_normal_enu:
    - 0.0
    - 0.0
    - 1.0
no_fly_volumes: []
inspections:
- id: stack
  description: Chimney stack leaning 6 m east over 18 m, bases level
  shape:
    kind: cylinder
    bottom_center:
      latitude_deg: 40.453360219
      longitude_deg: -3.726646337
      height_above_takeoff_m: 4.0
    top_center:
      latitude_deg: 40.453360219
      longitude_deg: -3.726575604
      height_above_takeoff_m: 22.0
    radius_m: 2.0
    base_normal_enu:
    - 0.0
    - 0.0
    - 1.0
  standoff:
    min_m: 5.0
    max_m: 7.0
  strategy:
    kind: normal
  processes:
  - id: stack-rgb
    sensor_id: rgb
    measurement_duration_s: 1.0
    measurement_period_s: 0.5
    linear_sampling_distance_m: 3.0
    angular_sampling_distance_deg: 45.0
    subfigures:
    - wall
    - top_circumference
- id: hopper
  description: 'Hopper under a silo: level rim at 20 m, outlet 4 m to the north-west'
  shape:
    kind: cone
    base_center:
      latitude_deg: 40.453360219
      longitude_deg: -3.727353663
      height_above_takeoff_m: 20.0
    apex:
      latitude_deg: 40.453387235
      longitude_deg: -3.72738903
      height_above_takeoff_m: 9.0
    radius_m: 4.0
    base_normal_enu:
    - 0.0
    - 0.0
    - 1.0
  standoff:
    min_m: 5.0
    max_m: 7.0
  strategy:
    kind: constant_tilt_normal_yaw
    tilt_deg: 10.0
  processes:
  - id: hopper-rgb
    sensor_id: rgb
    measurement_duration_s: 1.0
    measurement_period_s: 1.0
    linear_sampling_distance_m: 3.0
    angular_sampling_distance_deg: 45.0
    subfigures:
    - wall
- id: pipe
  description: Leaning pipe, bases normal to (0.2, 0, 1), cut by level planes
  shape:
    kind: truncated_cylinder
    bottom_center:
      latitude_deg: 40.453630384
      longitude_deg: -3.726941056
      height_above_takeoff_m: 2.0
    top_center:
      latitude_deg: 40.453630384
      longitude_deg: -3.726870323
      height_above_takeoff_m: 16.0
    radius_m: 1.2
    base_normal_enu:
    - 0.2
    - 0.0
    - 1.0
    bottom_plane:
      point:
        latitude_deg: 40.453630384
        longitude_deg: -3.726929267
        height_above_takeoff_m: 4.5
      normal_enu:
      - 0.0
      - 0.0
      - 1.0
    top_plane:
      point:
        latitude_deg: 40.453630384
        longitude_deg: -3.726882112
        height_above_takeoff_m: 13.5
      normal_enu:
      - 0.0
      - 0.0
      - 1.0
  standoff:
    min_m: 5.0
    max_m: 7.0
  strategy:
    kind: constant_tilt_yaw
    tilt_deg: -20.0
    yaw_deg: 270.0
  processes:
  - id: pipe-rgb
    sensor_id: rgb
    measurement_duration_s: 1.0
    measurement_period_s: 1.0
    linear_sampling_distance_m: 2.5
    angular_sampling_distance_deg: 30.0
    subfigures:
    - wall
    - top_circumference
visit_order: pattern
