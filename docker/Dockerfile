# rtl on the official ROS 2 Jazzy image, mirroring the tested install (tools/setup_env.py):
# ROS from apt here instead of PyPI wheels, the Python dependencies from requirements-docker.txt,
# the workspace built with colcon. Build from the repository root:
#   docker build -f docker/Dockerfile -t rtl .
#   docker run --rm -it rtl                       # rtl demo
# (Not buildable on the development machines, which have no Docker engine; keep it minimal.)
FROM ros:jazzy-ros-base

RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip python3-venv python3-colcon-common-extensions \
        ros-jazzy-rmw-fastrtps-cpp ros-jazzy-common-interfaces \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /rtl
COPY requirements.txt docker/requirements-docker.txt ./
# Everything but the ROS wheels (apt provides ROS in this image).
RUN pip3 install --break-system-packages --no-cache-dir -r requirements-docker.txt

COPY ros2_ws ros2_ws
RUN . /opt/ros/jazzy/setup.sh && cd ros2_ws && colcon build --symlink-install

COPY . .
ENV RMW_IMPLEMENTATION=rmw_fastrtps_cpp
# Confinement is the product default (rtl_common.dds); set RTL_DDS_PROFILE to opt into a network.
ENTRYPOINT ["/bin/bash", "-c", ". /opt/ros/jazzy/setup.sh && . /rtl/ros2_ws/install/setup.sh && exec \"$@\"", "--"]
CMD ["python3", "-m", "rtl_bringup.cli", "demo"]
