"""The remote estimator against a server in a thread: exact, timeouts, absent server, sim."""

from __future__ import annotations

import importlib.util
import threading
from collections.abc import Generator, Iterator

import pytest
from vpec_fake.camera import FakeCamera
from vpec_fake.estimator import FakeEstimator
from vpec_fake.world import FakeWorld
from vpec_remote.estimator import RemoteEstimator
from vpec_remote.server import EstimatorServer

from vpec_skills.errors import EstimatorError, InvalidInputError
from vpec_skills.interfaces import PressureEstimator
from vpec_skills.registry import load_estimator
from vpec_skills.skills import MakeContact, SkillContext
from vpec_skills.types import Frame, PressureImage


class _Gate(PressureEstimator):
    """Answers only once ``release`` is set: a server busier than the client's timeout."""

    gripper = "pneumatic"

    def __init__(self) -> None:
        self.release = threading.Event()
        self.inner = FakeEstimator()

    def estimate(self, frame: Frame) -> PressureImage:
        self.release.wait(10.0)
        return self.inner.estimate(frame)


def _serve(est: PressureEstimator) -> Generator[str, None, None]:
    server = EstimatorServer(est, "tcp://127.0.0.1:*", type(est).__name__)
    stop = threading.Event()
    thread = threading.Thread(target=server.serve, args=(stop,), daemon=True)
    thread.start()
    try:
        yield server.address
    finally:
        stop.set()
        thread.join()
        server.close()


@pytest.fixture
def address() -> Iterator[str]:
    yield from _serve(FakeEstimator())


def _frame() -> tuple[FakeWorld, Frame]:
    w = FakeWorld(lift=0.295, show_pressure=True)
    return w, FakeCamera(w).read()


def test_registered_and_raw_is_exactly_the_local_estimate(address: str) -> None:
    _w, frame = _frame()
    with load_estimator("remote", address=address, encoding="raw") as est:
        got = est.estimate(frame)
        assert est.served_by == "FakeEstimator"  # type: ignore[attr-defined]
    want = FakeEstimator().estimate(frame)
    assert got.force == pytest.approx(want.force, rel=1e-6)
    assert got.timestamp == frame.timestamp and got.pressure.shape == want.pressure.shape


def test_jpeg_is_close(address: str) -> None:
    w, frame = _frame()
    with RemoteEstimator(address, encoding="jpeg", quality=95) as est:
        assert est.estimate(frame).force == pytest.approx(w.force(), rel=0.15)


def test_a_late_reply_is_a_dropped_frame_and_then_discarded() -> None:
    gate = _Gate()
    for address in _serve(gate):
        _w, frame = _frame()
        with RemoteEstimator(address, timeout=0.2, encoding="raw") as est:
            assert est.gripper == "pneumatic"
            with pytest.raises(EstimatorError, match="no reply"):
                est.estimate(frame)
            gate.release.set()
            later = Frame(frame.image, frame.timestamp + 1.0, "fake", homography=frame.homography)
            est.timeout = 10.0
            assert est.estimate(later).timestamp == later.timestamp


def test_no_server_is_a_clear_error_at_open() -> None:
    est = RemoteEstimator("tcp://127.0.0.1:9", connect_timeout=0.2)
    with pytest.raises(EstimatorError, match="vpec serve estimator"):
        est.open()


def test_a_server_gone_after_open_gives_dropped_frames() -> None:
    _w, frame = _frame()
    gen = _serve(FakeEstimator())
    address = next(gen)
    est = RemoteEstimator(address, timeout=0.3, encoding="raw")
    est.open()
    gen.close()
    with pytest.raises(EstimatorError):
        est.estimate(frame)
    est.close()


def test_bad_options() -> None:
    with pytest.raises(InvalidInputError):
        RemoteEstimator("tcp://127.0.0.1:9", encoding="png")
    with pytest.raises(InvalidInputError):
        RemoteEstimator("tcp://127.0.0.1:9", timeout=0.0)


@pytest.mark.skipif(importlib.util.find_spec("mujoco") is None, reason="needs the [sim] extra")
def test_make_contact_in_the_sim_through_a_served_oracle() -> None:
    from vpec_skills.registry import load_camera, load_driver

    with load_driver("sim", scene="tendon_table", seed=0) as drv:
        cam = load_camera("sim", driver=drv, view=0, width=160, height=128)
        oracle = load_estimator("oracle", driver=drv, camera=cam)
        for address in _serve(oracle):
            with cam, RemoteEstimator(address, timeout=10.0, encoding="raw") as est:
                r = MakeContact(target_force=2.0, tolerance=0.3, max_force=6.0).run(
                    SkillContext(drv, cam, est))
            assert r.succeeded, r.message
            assert drv.ground_truth().force == pytest.approx(2.0, abs=0.6)  # type: ignore
