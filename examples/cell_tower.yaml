# Telecommunication tower: mast wall and antenna head, equipment cabin at the foot.
# Generated coordinates near Madrid; heights are above the take-off point.
id: cell-tower-0001
description: 'Telecommunication tower: mast wall and antenna head, equipment cabin at the foot.'
takeoff:
  latitude_deg: 40.453
  longitude_deg: -3.727
  altitude_amsl_m: 655.0
landing:
  latitude_deg: 40.453045027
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
- id: equipment-cabin
  shape:
    kind: prism
    base_vertices:
    - latitude_deg: 40.452810884
      longitude_deg: -3.726669917
      height_above_takeoff_m: 0.0
    - latitude_deg: 40.452810884
      longitude_deg: -3.726634551
      height_above_takeoff_m: 0.0
    - latitude_deg: 40.452828895
      longitude_deg: -3.726634551
      height_above_takeoff_m: 0.0
    - latitude_deg: 40.452828895
      longitude_deg: -3.726669917
      height_above_takeoff_m: 0.0
    top_offset_enu_m:
    - 0.0
    - 0.0
    - 2.6
no_fly_volumes: []
inspections:
- id: mast
  shape:
    kind: cylinder
    bottom_center:
      latitude_deg: 40.45281989
      longitude_deg: -3.726705283
      height_above_takeoff_m: 0.0
    top_center:
      latitude_deg: 40.45281989
      longitude_deg: -3.726705283
      height_above_takeoff_m: 24.8
    radius_m: 0.5
  standoff:
    min_m: 4.0
    max_m: 6.0
  strategy:
    kind: constant_tilt_normal_yaw
    tilt_deg: -10.0
  processes:
  - id: mast-rgb
    sensor_id: rgb
    measurement_duration_s: 1.0
    measurement_period_s: 1.0
    linear_sampling_distance_m: 3.0
    angular_sampling_distance_deg: 45.0
- id: antenna-head
  shape:
    kind: cylinder
    bottom_center:
      latitude_deg: 40.45281989
      longitude_deg: -3.726705283
      height_above_takeoff_m: 25.0
    top_center:
      latitude_deg: 40.45281989
      longitude_deg: -3.726705283
      height_above_takeoff_m: 30.0
    radius_m: 1.5
  standoff:
    min_m: 4.0
    max_m: 6.0
  strategy:
    kind: normal
  processes:
  - id: head-rgb
    sensor_id: rgb
    measurement_duration_s: 2.0
    measurement_period_s: 0.5
    linear_sampling_distance_m: 1.0
    angular_sampling_distance_deg: 20.0
    subfigures:
    - wall
    - top_base
visit_order: pattern
