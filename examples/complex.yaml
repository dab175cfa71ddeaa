# Water tower: pump-house roof (polygon), shaft (vertical cylinder), tank (truncated inverted cone).
# Generated coordinates near Madrid; heights are above the take-off point.
id: complex-0001
description: 'Water tower: pump-house roof (polygon), shaft (vertical cylinder), tank (truncated inverted cone).'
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
  - id: ir
    kind: thermal
    tilt_min_deg: -90.0
    tilt_max_deg: 30.0
    horizontal_fov_deg: 45.0
    vertical_fov_deg: 35.0
obstacles: []
no_fly_volumes: []
inspections:
- id: pump-house-roof
  shape:
    kind: polygon
    vertices:
    - latitude_deg: 40.453243147
      longitude_deg: -3.727447973
      height_above_takeoff_m: 4.0
    - latitude_deg: 40.453243148
      longitude_deg: -3.727259353
      height_above_takeoff_m: 4.0
    - latitude_deg: 40.453315192
      longitude_deg: -3.727259353
      height_above_takeoff_m: 4.0
    - latitude_deg: 40.453315192
      longitude_deg: -3.727353663
      height_above_takeoff_m: 4.0
    - latitude_deg: 40.453387236
      longitude_deg: -3.727353663
      height_above_takeoff_m: 4.0
    - latitude_deg: 40.453387235
      longitude_deg: -3.727447974
      height_above_takeoff_m: 4.0
  standoff:
    min_m: 6.0
    max_m: 8.0
  strategy:
    kind: normal
    yaw_when_vertical_deg: 0.0
  processes:
  - id: roof-ir
    sensor_id: ir
    measurement_duration_s: 1.0
    measurement_period_s: 1.0
    linear_sampling_distance_m: 2.0
- id: shaft
  shape:
    kind: cylinder
    bottom_center:
      latitude_deg: 40.453351213
      longitude_deg: -3.727400818
      height_above_takeoff_m: 4.0
    top_center:
      latitude_deg: 40.453351213
      longitude_deg: -3.727400818
      height_above_takeoff_m: 20.0
    radius_m: 1.5
  standoff:
    min_m: 5.0
    max_m: 7.0
  strategy:
    kind: normal
  processes:
  - id: shaft-rgb
    sensor_id: rgb
    measurement_duration_s: 2.0
    measurement_period_s: 1.0
    linear_sampling_distance_m: 2.0
    angular_sampling_distance_deg: 30.0
- id: tank
  shape:
    kind: truncated_cone
    base_center:
      latitude_deg: 40.453351213
      longitude_deg: -3.727400818
      height_above_takeoff_m: 28.0
    apex:
      latitude_deg: 40.453351213
      longitude_deg: -3.727400818
      height_above_takeoff_m: 16.0
    radius_m: 6.0
    bottom_plane:
      point:
        latitude_deg: 40.453351213
        longitude_deg: -3.727400818
        height_above_takeoff_m: 27.5
      normal_enu:
      - 0.0
      - 0.0
      - 1.0
    top_plane:
      point:
        latitude_deg: 40.453351213
        longitude_deg: -3.727400818
        height_above_takeoff_m: 20.5
      normal_enu:
      - 0.0
      - 0.0
      - -1.0
  standoff:
    min_m: 5.0
    max_m: 7.0
  strategy:
    kind: normal
  processes:
  - id: tank-rgb
    sensor_id: rgb
    measurement_duration_s: 2.0
    measurement_period_s: 1.0
    linear_sampling_distance_m: 1.5
    angular_sampling_distance_deg: 20.0
    subfigures:
    - wall
    - bottom_base
  - id: tank-ir
    sensor_id: ir
    measurement_duration_s: 1.0
    measurement_period_s: 0.5
    linear_sampling_distance_m: 3.0
    angular_sampling_distance_deg: 40.0
visit_order: pattern
