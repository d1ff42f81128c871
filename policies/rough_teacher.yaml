task: rough
robot: anymal_c
num_envs: 1024
physics_dt: 0.0050000000000000001
substeps: 4
threads: 2
spawn_clearance: 0.02
ftg.base_frequency: 1.25
ftg.clearance: 0.20000000000000001
ftg.max_frequency: 4
ftg.stance_height: 0
action.frequency_scale: 1
action.joint_scale: 0.25
action.clip: 10
rewards.tracking_lin_vel: 1
rewards.tracking_yaw_rate: 0.5
rewards.sigma_lin: 0.25
rewards.sigma_yaw: 0.25
rewards.lin_vel_z: -2
rewards.ang_vel_xy: -0.050000000000000003
rewards.target_acceleration: -0.01
rewards.torque: -1.0000000000000001e-05
rewards.joint_speed_limit: -1
rewards.soft_speed_limit: 0.90000000000000002
rewards.foot_slip: -0.10000000000000001
rewards.only_positive: true
termination.episode_length_s: 20
termination.max_tilt: 1
termination.base_contact: true
termination.thigh_contact: true
termination.max_base_speed: 50
termination.max_joint_speed: 200
randomization.design_mode: random
randomization.fixed_design.q_bar: 0
randomization.fixed_design.a: 0
randomization.fixed_design.b: 0
randomization.fixed_design.phi0: 0
randomization.qbar_jitter: 0
randomization.friction: [0.5, 2]
randomization.push_force: 50
randomization.push_torque: 50
randomization.push_interval: [4, 8]
randomization.push_duration: 0.10000000000000001
randomization.link_mass: 0.10000000000000001
randomization.payload_mass: 0
randomization.command_x: [0.5, 1.2]
randomization.command_y: [-0.29999999999999999, 0.29999999999999999]
randomization.command_yaw: [-0.5, 0.5]
randomization.command_resample_s: 10
randomization.spawn_offset: 0.5
history.delay_1: 0.01
history.delay_2: 0.02
observation.height_scan: true
cam.spring_stiffness: 4154
cam.anchor_x: -0.20000000000000001
cam.anchor_y: 0
cam.max_spring_force: 1000
cam.max_spring_travel: 0.20000000000000001
design_bounds.q_bar: [0, 1.5]
design_bounds.a: [0, 0.10000000000000001]
design_bounds.b: [0, 0.10000000000000001]
design_bounds.phi0: [-1.5707963267948966, 1.5707963267948966]
curriculum.num_rows: 10
curriculum.columns: [stepping_stones, stepping_stones, rough, flat]
curriculum.tile_size: 8
curriculum.cell_size: 0.10000000000000001
curriculum.border: 2
curriculum.platform_size: 2
curriculum.max_init_row: 4
curriculum.min_init_row: 0
curriculum.seed: 0
train.iterations: 2000
policy.latent_dim: 64
policy.encoder_hidden: [256, 128]
policy.actor_hidden: [256, 128, 64]
policy.critic_hidden: [256, 128, 64]
policy.activation: elu
policy.init_noise_std: 1
policy.normalize_observations: true
ppo.gamma: 0.99000001
ppo.lambda: 0.949999988
ppo.clip_param: 0.200000003
ppo.use_clipped_value_loss: true
ppo.value_loss_coef: 1
ppo.entropy_coef: 0.00999999978
ppo.num_learning_epochs: 5
ppo.num_mini_batches: 4
ppo.learning_rate: 0.00100000005
ppo.adaptive_lr: true
ppo.desired_kl: 0.00999999978
ppo.max_grad_norm: 1
ppo.max_action_std: 0.5
runner.num_steps_per_env: 24
runner.save_interval: 50
runner.seed: 1
