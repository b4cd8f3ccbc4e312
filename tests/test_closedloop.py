"""Closing controller loops: against python-control's feedback on the same systems."""

from __future__ import annotations

import control as ct
import numpy as np

from interarea.design.linear.closedloop import close_loop, close_loops
from interarea.design.linear.linearize import LinearModel


def model(rng, n=6, d_nonzero=True):
    a = rng.normal(size=(n, n)) - 4 * np.eye(n)
    b = rng.normal(size=(n, 3))
    c = rng.normal(size=(4, n))
    d = 0.1 * rng.normal(size=(4, 3)) if d_nonzero else np.zeros((4, 3))
    return LinearModel(a=a, b=b, c=c, d=d, state_names=[f"x{i}" for i in range(n)],
                       input_names=["csc.u_ss", "svc.u_ss", "cps.u_ss"],
                       output_names=["y0", "y1", "y2", "y3"], x0=np.zeros(n), u0=np.zeros(3),
                       y0=np.zeros(4))


def test_single_loop_equals_control_feedback_with_feedthrough():
    rng = np.random.default_rng(1)
    lin = model(rng)
    k = ct.ss([[-2.0, 1.0], [0.0, -5.0]], [[1.0], [2.0]], [[0.5, -0.3]], [[0.2]])
    cl = close_loop(lin, "svc.u_ss", "y2", k, "K_svc")
    # python-control: positive feedback of the whole plant with a controller that
    # maps output y2 to input svc.u_ss only.
    p = ct.ss(lin.a, lin.b, lin.c, lin.d)
    kbig = ct.ss(k.A, k.B @ np.array([[0, 0, 1, 0]]), np.array([[0], [1], [0]]) @ k.C,
                 np.array([[0], [1], [0]]) @ k.D @ np.array([[0, 0, 1, 0]]))
    ref = ct.feedback(p, kbig, sign=+1)
    w = np.array([0.3, 1.7, 4.0])
    for s in 1j * w:
        assert np.allclose(cl.c @ np.linalg.solve(s * np.eye(cl.a.shape[0]) - cl.a, cl.b) + cl.d,
                           np.asarray(ref(s)), atol=1e-10)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(cl.a)), np.sort_complex(ref.poles()), atol=1e-9)
    assert cl.state_names[-2:] == ["K_svc.x1", "K_svc.x2"]


def test_sequential_loops_commute_for_the_poles():
    rng = np.random.default_rng(2)
    lin = model(rng, d_nonzero=False)
    k1 = ct.ss([[-1.0]], [[1.0]], [[0.7]], [[0.0]])
    k2 = ct.ss([[-3.0]], [[2.0]], [[-0.4]], [[0.1]])
    ab = close_loops(lin, {"csc": ("y0", k1), "cps": ("y3", k2)})
    ba = close_loops(lin, {"cps": ("y3", k2), "csc": ("y0", k1)})
    assert np.allclose(np.sort_complex(np.linalg.eigvals(ab.a)), np.sort_complex(np.linalg.eigvals(ba.a)),
                       atol=1e-9)


def test_static_gain_controller():
    rng = np.random.default_rng(3)
    lin = model(rng, d_nonzero=False)
    k = ct.ss([], [], [], [[0.5]])
    cl = close_loop(lin, "csc.u_ss", "y1", k, "K_csc")
    assert np.allclose(cl.a, lin.a + 0.5 * lin.b[:, [0]] @ lin.c[[1], :])
