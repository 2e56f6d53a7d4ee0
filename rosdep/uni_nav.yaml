# A rosdep source for the one dependency in package.xml without a rosdep key of its own: Debian's LibTorch.
#   echo "yaml file://$(pwd)/rosdep/uni_nav.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-uni_nav.list
#   rosdep update && rosdep install --from-paths . --ignore-src -y
libtorch-dev:
  debian: [libtorch-dev]
