"""The ``funnel-mj`` group: start-up, exit codes, shared helpers, ``list``.

Exit codes: 0 all bounds hold, 1 a bound failed (or the simulation failed), 2 bad input,
130 interrupted (Ctrl-C or SIGTERM).
"""

from __future__ import annotations

import gc
import os
import sys
from typing import TYPE_CHECKING, Any, NoReturn

import click

if TYPE_CHECKING:
    pass


def _fail(msg: str, code: int = 2) -> NoReturn:
    click.echo(f"error: {msg}", err=True)
    sys.exit(code)


def _worst(v: Any) -> float:
    """The largest value of a metric (per-channel lists: the worst channel)."""
    return float(max(v)) if isinstance(v, list) else float(v)


def _table(summary: dict[str, Any]) -> str:
    from ..outputs.tables import run_table

    return run_table(summary)


def _program_start_up() -> None:
    """Start-up settings of the ``funnel-mj`` program (not of in-process callers).

    ``MUJOCO_GL=disable`` (unless the user set it): the CLI never uses MuJoCo's OpenGL context,
    so GLFW is not loaded. The collector runs every 100 000 new container objects: the start-up
    allocates about a million long-lived ones (modules, classes, numba's registries).
    """
    os.environ.setdefault("MUJOCO_GL", "disable")
    gc.set_threshold(100_000, 50, 100)


class _Group(click.Group):
    """Ctrl-C or SIGTERM anywhere: one line, exit 130 (not click's "Aborted!" and 1).

    Run as a program (``funnel-mj``, i.e. ``main()``), SIGTERM is made to act like Ctrl-C and
    both are ignored once the command has finished; in-process callers (``main.main([...])``,
    click's test runner) keep their own signal handlers.
    """

    _program = False

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from .. import interrupts

        _program_start_up()
        self._program = True
        interrupts.install()
        try:
            return super().__call__(*args, **kwargs)
        finally:
            interrupts.block()  # finished: a late signal must not kill a complete run
            # The interpreter's shutdown collects every object left (numba's and MuJoCo's
            # millions): frozen, they are skipped, which makes the exit several times faster.
            # Files are closed by then (write_run and the recordings close their own).
            gc.freeze()

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        """Click's usage errors as one line too: ``error: Invalid value for '--seed': ...``."""
        base: Any = super()  # click overloads main() on standalone_mode
        if not standalone_mode:
            return base.main(*args, standalone_mode=False, **kwargs)
        try:
            base.main(*args, standalone_mode=False, **kwargs)
        except click.exceptions.Exit as exc:
            sys.exit(exc.exit_code)
        except click.ClickException as exc:
            ctx = getattr(exc, "ctx", None)
            where = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
            click.echo(f"error: {exc.format_message()}{where}", err=True)
            sys.exit(exc.exit_code)
        except click.exceptions.Abort:
            click.echo("\ninterrupted", err=True)
            sys.exit(130)
        sys.exit(0)

    def invoke(self, ctx: click.Context) -> Any:
        from .. import interrupts
        from ..engine._mjlog import quiet_mujoco_log

        quiet_mujoco_log()
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            if self._program:
                interrupts.block()
            click.echo("\ninterrupted", err=True)
            sys.exit(interrupts.INTERRUPTED)


@click.group(cls=_Group, context_settings={"max_content_width": 100})
@click.version_option(package_name="funnel-mj")
def main() -> None:
    """funnel_mj: funnel control on MuJoCo plants (Manutec r3, URDF arms, two-mass servo, ACC92).

    Exit codes: 0 every bound holds, 1 a bound failed or a simulation failed (diverged, or a
    sensor returned NaN; run keeps the rows before it), 2 bad input (one line naming the key
    or option, nothing written), 130 interrupted.
    """


@main.command("list", short_help="List the packaged scenarios.")
def list_cmd() -> None:
    """List the packaged scenarios."""
    from ..scenario import load_raw, packaged_scenarios

    for name in packaged_scenarios():
        raw, _ = load_raw(name)
        click.echo(f"{name:<26} {raw.get('description', '')}")
