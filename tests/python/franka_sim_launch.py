"""Starts franka-sim (pip `franka-sim`) on 127.0.0.1 with the real robot's reflexes on, offline.

Run with the Python of franka-sim's own virtual environment (it pins numpy 1.26.4 and
mujoco < 3.3, which the test environment does not have; see franka_sim_env.py):

    <venv>/bin/python franka_sim_launch.py FR3_XML

FR3_XML is a MuJoCo model of the FR3 that loads offline (franky-sim's `assets/fr3.xml` with its
`meshdir` made absolute, written by franka_sim_env.py); franka-sim would otherwise download its
model at start-up. franka-sim's command line binds every interface, so the server is built here,
bound to loopback, with `enforce_motion_limits` (torque-discontinuity reflex) and
`enforce_comm_constraints` (lost-cycle reflex) on, and without the gripper server (port 1338).
SIGTERM / SIGINT stop it cleanly.
"""
import logging
import os
import signal
import sys


def main() -> None:
    if len(sys.argv) != 2:
        sys.exit("usage: franka_sim_launch.py FR3_XML")
    os.environ["FR3_MJCF"] = sys.argv[1]
    # its reflex aborts and real-time-factor warnings go to the log the test prints on failure
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from franka_sim import FrankaSimServer

    def interrupt(*_):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)
    server = FrankaSimServer(host="127.0.0.1", enable_gripper=False, enforce_motion_limits=True,
                             enforce_comm_constraints=True)
    try:
        print("franka-sim: serving on 127.0.0.1 with motion limits and communication constraints enforced", flush=True)
        server.start()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()


if __name__ == "__main__":
    main()
