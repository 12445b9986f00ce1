# Local rosdep definitions of the pip keys in package.xml (for a rosdistro without them).
# Use: echo "yaml file://$PWD/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-predictive-ik.list
#      rosdep update && rosdep install --from-paths src --ignore-src -y
python3-daqp-pip:
  ubuntu: {pip: {packages: [daqp]}}
  debian: {pip: {packages: [daqp]}}
python3-numba-pip:
  ubuntu: {pip: {packages: [numba]}}
  debian: {pip: {packages: [numba]}}
python3-osqp-pip:
  ubuntu: {pip: {packages: [osqp]}}
  debian: {pip: {packages: [osqp]}}
python3-mujoco-pip:
  ubuntu: {pip: {packages: [mujoco]}}
  debian: {pip: {packages: [mujoco]}}
python3-rosbags-pip:
  ubuntu: {pip: {packages: [rosbags]}}
  debian: {pip: {packages: [rosbags]}}
