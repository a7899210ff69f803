# rosdep keys for the dependencies rosdistro has none for: pip packages, at the versions
# requirements.txt pins (tests/test_packages.py keeps the two equal). Make rosdep read it:
#   echo "yaml file://$PWD/ros2_ws/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-drone-ltl.list
#   rosdep update && rosdep install --from-paths ros2_ws/src --ignore-src -y
python3-ltlf2dfa-pip:
  debian:
    pip:
      packages: [ltlf2dfa==2.0.0]
  ubuntu:
    pip:
      packages: [ltlf2dfa==2.0.0]
python3-pymavlink-pip:
  debian:
    pip:
      packages: [pymavlink==2.4.50]
  ubuntu:
    pip:
      packages: [pymavlink==2.4.50]
python3-pyrosm-pip:
  debian:
    pip:
      packages: [pyrosm==0.25.0]
  ubuntu:
    pip:
      packages: [pyrosm==0.25.0]
python3-safetensors-pip:
  debian:
    pip:
      packages: [safetensors==0.8.0]
  ubuntu:
    pip:
      packages: [safetensors==0.8.0]
python3-threadpoolctl-pip:
  debian:
    pip:
      packages: [threadpoolctl==3.8.0]
  ubuntu:
    pip:
      packages: [threadpoolctl==3.8.0]
