# The paper's method (Bonin-Font, Ortiz, Oliver 2010): every addition beyond it switched back,
# the "Paper behaviour" column of README's "Beyond the paper" table (a test keeps them equal).
# An overlay: --params config/paper.yaml for the tools, after the defaults for the node
# (--params-file config/ipt_nav.yaml --params-file config/paper.yaml).
/**:
  ros__parameters:
    yaw_refine_rad: 0.0
    max_baseline_m: 0.031
    triangulate_obstacles: false
    obstacle_inflation_m: 0.0
    steering_rule: widest
    min_speed_fraction: 1.0
    floor_end_range_m: 0.0
    contact_memory_s: 0.0
    blocked_turn_rad_s: 0.0
    stop_distance_m: 0.0
    min_flow_fraction: 0.0
    contrast_clip_limit: 0.0
    min_floor_features: 0
    track_max_baseline_m: 0.0
    triangulated_confirm_m: 0.0
    classifier_mode: paper
