# A rosdep source for the dependencies in package.xml without a rosdep key of their own: Debian's LibTorch and
# OpenCV's data files (the Haar cascades uni_anonymize falls back to) and contrib modules (cv::rgbd); Slurm and munge (the uni_corpus_slurm test).
# Chromium and python3-websocket (the phone_browser test), qrencode (phone_receiver ~web_port): not sure the base rosdep lists them for Debian.
#   echo "yaml file://$(pwd)/rosdep/uni_nav.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-uni_nav.list
#   rosdep update && rosdep install --from-paths . --ignore-src -y
libtorch-dev:
  debian: [libtorch-dev]
opencv-data:
  debian: [opencv-data]
libopencv-contrib-dev:
  debian: [libopencv-contrib-dev]
slurm-wlm:
  debian: [slurm-wlm]
munge:
  debian: [munge]
chromium:
  debian: [chromium]
python3-websocket:
  debian: [python3-websocket]
qrencode:
  debian: [qrencode]
