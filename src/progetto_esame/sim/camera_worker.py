"""The robot camera rendered in a separate process, beside the physics.

A 1280x720 frame costs ~50 ms of CPU (pybullet's EGL renderer on Mesa llvmpipe),
as much as ~700 physics steps. :class:`CameraWorker` keeps a second pybullet client
with the static world (walls, obstacles, markers: nothing in it moves, and the robot
is behind its own camera) in a child process, renders there from the camera pose
it is sent, and hands the frame back through shared memory. The simulator asks for
a frame, goes on stepping on its own core, and collects it a little later: a camera
with a small latency, as real ones have.
"""
import argparse
import os
import pickle
import signal
import socket
import subprocess
import sys
from multiprocessing import shared_memory
from multiprocessing.connection import Connection

import numpy as np

__all__ = ['CameraWorker']


def _serve(conn, shm_name):
    """The child: builds the world it is sent, then renders every (eye, forward, up)."""
    from multiprocessing import resource_tracker

    from .simulation import Simulation
    shm = shared_memory.SharedMemory(name=shm_name)
    # the parent owns the segment: Python 3.11 registers attached ones too, and would
    # unlink it (with a warning) when this process ends
    resource_tracker.unregister(shm._name, 'shared_memory')
    try:
        world, config = pickle.loads(conn.recv_bytes())
        sim = Simulation(world, config=config, robot=False)
        frame = np.ndarray((config.camera_height, config.camera_width, 3), np.uint8, shm.buf)
        conn.send(('ready', sim.renderer_name))
        while True:
            req = conn.recv()
            if req is None:
                break
            frame[...] = sim.render(*req)
            conn.send(('frame', None))
        sim.close()
    except EOFError:              # the parent went away
        pass
    except Exception as e:  # noqa: BLE001 (reported to the parent, which falls back)
        try:
            conn.send(('error', '%s: %s' % (type(e).__name__, e)))
        except OSError:
            pass
    finally:
        shm.close()


class CameraWorker:
    """Renders camera frames of ``world`` in a child process, one request at a time."""

    def __init__(self, world, config, start_timeout=60.0):
        h, w = config.camera_height, config.camera_width
        self.shape = (h, w, 3)
        self.pending = False
        self._shm = shared_memory.SharedMemory(create=True, size=h * w * 3)
        # a fresh interpreter (not a fork of a process with rospy's threads in it)
        ours, theirs = socket.socketpair()
        env = dict(os.environ)
        lib = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        env['PYTHONPATH'] = os.pathsep.join([lib] + [p for p in [env.get('PYTHONPATH')] if p])
        self._proc = subprocess.Popen(
            [sys.executable, '-m', 'progetto_esame.sim.camera_worker', str(theirs.fileno()),
             self._shm.name], pass_fds=[theirs.fileno()], stdout=subprocess.DEVNULL, env=env)
        theirs.close()
        self._conn = Connection(ours.detach())
        self._conn.send_bytes(pickle.dumps((world, config)))
        if not self._conn.poll(start_timeout):
            self.close()
            raise RuntimeError('camera worker did not start within %.0f s' % start_timeout)
        try:
            kind, info = self._conn.recv()
        except (EOFError, ConnectionResetError):
            kind, info = 'error', 'it exited with status %s' % self._proc.wait(5)
        if kind != 'ready':
            self.close()
            raise RuntimeError('camera worker failed: %s' % info)
        self.renderer_name = info

    def request(self, eye, forward, up):
        """Starts rendering from this camera pose (one request at a time)."""
        if self.pending:
            raise RuntimeError('a frame is still being rendered')
        self._conn.send((np.asarray(eye, float), np.asarray(forward, float),
                         np.asarray(up, float)))
        self.pending = True

    def ready(self) -> bool:
        """True when the requested frame is done (never blocks)."""
        return self.pending and self._conn.poll()

    def result(self, timeout=30.0) -> np.ndarray:
        """The requested frame (H x W x 3 uint8, a copy), waiting for it if needed."""
        if not self.pending:
            raise RuntimeError('no frame was requested')
        if not self._conn.poll(timeout):
            raise RuntimeError('camera worker gave no frame within %.0f s' % timeout)
        self.pending = False
        kind, info = self._conn.recv()
        if kind != 'frame':
            raise RuntimeError('camera worker failed: %s' % info)
        return np.ndarray(self.shape, np.uint8, self._shm.buf).copy()

    def close(self) -> None:
        """Stops the child and frees the shared memory."""
        try:
            self._conn.send(None)
        except OSError:
            pass
        try:
            self._proc.wait(5.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._conn.close()
        self._shm.close()
        try:
            self._shm.unlink()
        except FileNotFoundError:
            pass


def main(argv=None):
    """Entry point of the child process: ``python -m progetto_esame.sim.camera_worker FD SHM``."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('fd', type=int)
    ap.add_argument('shm')
    a = ap.parse_args(argv)
    # a Ctrl-C reaches the whole process group: the parent (the bridge) decides when
    # the renderer ends, by closing the pipe or sending None
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _serve(Connection(a.fd), a.shm)


if __name__ == '__main__':
    main()
