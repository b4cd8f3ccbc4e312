"""A lean wait on a fixed set of subscriptions: the hot path of the lockstep loops.

The lockstep protocol needs one thing on its hot path: "block until one of
these subscriptions has data, or a guard condition fires, then take what is
there". :class:`SubscriptionWaiter` does that and nothing else; callers keep
an rclpy executor for everything else (parameter services), which they spin
when the hot path is idle.

Why not an rclpy executor (``bench/ros_hotpath.py`` times both, part 3):
``SingleThreadedExecutor.spin_once`` rebuilds its wait set from every entity
of the node (parameter services, timers, guard conditions) on each call,
which costs many times this wait per message; ``rclpy.experimental.
EventsExecutor`` takes a message as fast, but its callback-based design
supports no guard condition, and the loops wait on two: rclpy's SIGINT guard
and the caller's own (``guards``, e.g. the stop guard of
:mod:`interarea.controllers.stopsignals`), so that a stop signal or Ctrl-C
ends a wait at once. rclpy has no public wait set, so this module uses the
one ``rclpy.wait_for_message`` uses; :func:`_new_wait_set` and
:func:`_wait_and_take` are the project's only use of rclpy internals.
"""

from __future__ import annotations

# _rclpy is rclpy's internal binding: used by _new_wait_set and _wait_and_take only (the docstring says why).
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerGuardCondition


def _new_wait_set(context, n_subscriptions: int, n_guards: int):
    """An rcl wait set for ``n_subscriptions`` subscriptions and ``n_guards`` guard conditions."""
    return _rclpy.WaitSet(n_subscriptions, n_guards, 0, 0, 0, 0, context.handle)


def _wait_and_take(wait_set, subscriptions: list, guards: list, timeout_ns: int) -> list:
    """Wait (``timeout_ns`` < 0: forever) until a subscription has data or a guard fires; take every ready message.

    Returns
    -------
    list of (subscription, message)
    """
    wait_set.clear_entities()
    for s in subscriptions:
        wait_set.add_subscription(s.handle)
    for g in guards:
        wait_set.add_guard_condition(g.handle)
    wait_set.wait(timeout_ns)
    ready = set(wait_set.get_ready_entities("subscription"))
    out = []
    for s in subscriptions:
        if s.handle.pointer not in ready:
            continue
        while True:
            taken = s.handle.take_message(s.msg_type, s.raw)
            if taken is None:
                break
            out.append((s, taken[0]))
    return out


class SubscriptionWaiter:
    """Block on a few subscriptions and take what they have.

    Parameters
    ----------
    node : rclpy.node.Node
    subscriptions : list of rclpy.subscription.Subscription
        Their callbacks are not called; :meth:`wait` returns the messages.
    guards : list of rclpy.guard_condition.GuardCondition, optional
        More conditions that end a wait when triggered.
    """

    def __init__(self, node, subscriptions, guards=()):
        self._subs = list(subscriptions)
        self._sigint = SignalHandlerGuardCondition(context=node.context)
        self._guards = [self._sigint] + list(guards)
        self._ws = _new_wait_set(node.context, len(self._subs), len(self._guards))

    def wait(self, timeout_s: float | None) -> list:
        """Wait up to ``timeout_s`` (None: forever) and take every ready message.

        Returns
        -------
        list of (subscription, message)
            In the order taken; empty on timeout or on a signal.
        """
        timeout_ns = -1 if timeout_s is None else max(0, int(timeout_s * 1e9))
        return _wait_and_take(self._ws, self._subs, self._guards, timeout_ns)

    def destroy(self) -> None:
        self._sigint.destroy()
