# A bookshelf and two cans on a table in front of a Panda, as a MoveIt planning scene
# (moveit_msgs/PlanningScene, in MotionBenchMaker's YAML form: positions [x, y, z], orientations
# [x, y, z, w]; cylinders' dimensions are [height, radius]). Read by examples/moveit_bookshelf.toml.
# The allowed collision matrix lets the robot's base stand on the table.
name: bookshelf
robot_model_name: panda
world:
  collision_objects:
    - header: {frame_id: panda_link0}
      id: table
      primitives:
        - {type: box, dimensions: [1.0, 1.4, 0.1]}
      primitive_poses:
        - {position: [0.5, 0.0, -0.051], orientation: [0, 0, 0, 1]}
    - header: {frame_id: panda_link0}
      id: bookshelf
      pose: {position: [0.75, 0.0, 0.0], orientation: [0, 0, 0, 1]}
      primitives:
        - {type: box, dimensions: [0.3, 0.6, 0.02]}
        - {type: box, dimensions: [0.3, 0.6, 0.02]}
        - {type: box, dimensions: [0.3, 0.6, 0.02]}
        - {type: box, dimensions: [0.3, 0.02, 0.5]}
        - {type: box, dimensions: [0.3, 0.02, 0.5]}
        - {type: box, dimensions: [0.02, 0.6, 0.5]}
      primitive_poses:
        - {position: [0.0, 0.0, 0.01], orientation: [0, 0, 0, 1]}
        - {position: [0.0, 0.0, 0.25], orientation: [0, 0, 0, 1]}
        - {position: [0.0, 0.0, 0.49], orientation: [0, 0, 0, 1]}
        - {position: [0.0, -0.29, 0.25], orientation: [0, 0, 0, 1]}
        - {position: [0.0, 0.29, 0.25], orientation: [0, 0, 0, 1]}
        - {position: [0.14, 0.0, 0.25], orientation: [0, 0, 0, 1]}
    - header: {frame_id: panda_link0}
      id: can
      primitives:
        - {type: cylinder, dimensions: [0.12, 0.033]}
        - {type: cylinder, dimensions: [0.12, 0.033]}
      primitive_poses:
        - {position: [0.45, -0.3, 0.06], orientation: [0, 0, 0, 1]}
        - {position: [0.45, 0.3, 0.06], orientation: [0, 0, 0, 1]}
allowed_collision_matrix:
  entry_names: [panda_link0, table]
  entry_values:
    - enabled: [false, true]
    - enabled: [true, false]
