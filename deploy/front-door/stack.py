"""Start the Dagster UI behind a front door with passwords, on this machine:

- ``dagster-daemon`` (the run queue, sensors and schedules);
- ``dagster-webserver`` on 127.0.0.1 for operators (the full UI);
- a second ``dagster-webserver --read-only`` on 127.0.0.1 for analysts;
- nginx (Debian's ``nginx-light`` or ``nginx``) in front of both, asking for the passwords of
  ``--operators`` and ``--analysts`` (htpasswd files: ``htpasswd -c -B FILE NAME``).

The webservers are reachable only through nginx; nginx listens on ``--listen`` (127.0.0.1 by default).
Everything runs in the foreground and stops together on Ctrl-C or SIGTERM. The instance is the
project's (``$DAGSTER_HOME``, else ``data/dagster_home``), as for ``gaze-pipeline dev``.

    python deploy/front-door/stack.py --operators ops.htpasswd --analysts analysts.htpasswd
"""

import argparse
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CONFIG = Path(__file__).resolve().with_name("nginx.conf")


class StackError(Exception):
    """Refused before anything started: the message says what to do."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def check_htpasswd(path: Path, option: str) -> Path:
    """``path`` if it is a readable htpasswd file with at least one ``name:hash`` line."""
    path = Path(path).resolve()
    make = f"make it with: htpasswd -c -B {path} NAME (Debian package apache2-utils)"
    if not path.is_file():
        raise StackError(f"{option} {path}: no such file; {make}")
    try:
        lines = [line for line in path.read_text().splitlines() if line.strip() and not line.startswith("#")]
    except (OSError, UnicodeDecodeError) as err:
        why = getattr(err, "strerror", None) or err
        raise StackError(f"{option} {path}: cannot be read ({why}); {make}") from err
    if not lines or not all(":" in line for line in lines):
        raise StackError(f"{option} {path}: not an htpasswd file (NAME:HASH lines); {make}")
    return path


def nginx_config(runtime: Path, listen: str, ports: dict, operators: Path, analysts: Path) -> str:
    # As root, nginx's workers drop to nobody, which must read the password files and the folder.
    user = "user nobody nogroup;" if os.geteuid() == 0 else ""
    fields = {
        "RUNTIME": str(runtime), "USER": user, "LISTEN": listen, "OPERATORS": str(operators),
        "ANALYSTS": str(analysts), "OPERATOR_PORT": ports["operator"], "ANALYST_PORT": ports["analyst"],
        "OPERATOR_UPSTREAM": ports["operator_upstream"], "ANALYST_UPSTREAM": ports["analyst_upstream"],
    }  # fmt: skip
    text = CONFIG.read_text()
    for key, value in fields.items():
        text = text.replace(f"@{key}@", str(value))
    return text


def _serving(url: str) -> bool:
    try:
        with urllib.request.urlopen(f"{url}/server_info", timeout=2) as answer:
            return answer.status == 200
    except OSError:
        return False


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--operators", type=Path, required=True, help="htpasswd file of the operators")
    parser.add_argument("--analysts", type=Path, required=True, help="htpasswd file of the analysts")
    parser.add_argument("--listen", default="127.0.0.1", help="address nginx listens on (default 127.0.0.1)")
    parser.add_argument("--operator-port", type=int, default=8080, help="the operators' door (default 8080)")
    parser.add_argument("--analyst-port", type=int, default=8081, help="the analysts' door (default 8081)")
    parser.add_argument("--runtime", type=Path, help="folder for nginx's files and the logs (default: new)")
    args = parser.parse_args(argv)
    try:
        operators = check_htpasswd(args.operators, "--operators")
        analysts = check_htpasswd(args.analysts, "--analysts")
        nginx = shutil.which("nginx") or ("/usr/sbin/nginx" if Path("/usr/sbin/nginx").is_file() else None)
        if nginx is None:
            raise StackError("nginx is not installed: apt-get install nginx-light (or nginx)")
        sys.path.insert(0, str(ROOT))
        from gaze_pipeline.cli import _dagster_env

        env = _dagster_env()
    # StackError, and the project's own checks (DAGSTER_HOME, GAZE_PREVIEWS), each its one line
    except Exception as err:
        print(f"stack.py: error: {err}", file=sys.stderr)
        return 2
    runtime = args.runtime or Path(tempfile.mkdtemp(prefix="gaze-front-door-"))
    runtime.mkdir(parents=True, exist_ok=True)
    ports = {"operator": args.operator_port, "analyst": args.analyst_port}
    ports |= {"operator_upstream": free_port(), "analyst_upstream": free_port()}
    if os.geteuid() == 0:
        runtime.chmod(0o755)
    (runtime / "nginx.conf").write_text(nginx_config(runtime, args.listen, ports, operators, analysts))
    bin_dir = Path(sys.executable).parent
    workspace = str(ROOT / "workspace.yaml")

    def webserver(port: int, *extra: str) -> list[str]:
        server = str(bin_dir / "dagster-webserver")
        return [server, "-w", workspace, "-h", "127.0.0.1", "-p", str(port), *extra]

    commands = {
        "daemon": [str(bin_dir / "dagster-daemon"), "run", "-w", workspace],
        "operator webserver": webserver(ports["operator_upstream"]),
        "analyst webserver": webserver(ports["analyst_upstream"], "--read-only"),
        "nginx": [nginx, "-p", str(runtime), "-c", str(runtime / "nginx.conf"), "-g", "daemon off;"],
    }
    started: dict[str, subprocess.Popen] = {}

    def stop() -> None:
        for process in reversed(started.values()):
            if process.poll() is None:
                process.terminate()
        for process in started.values():
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                process.kill()

    def stopped(*_) -> None:
        stop()
        sys.exit(0)

    signal.signal(signal.SIGTERM, stopped)
    signal.signal(signal.SIGINT, stopped)
    try:
        for name, command in commands.items():
            log = (runtime / f"{name.replace(' ', '_')}.log").open("w")
            started[name] = subprocess.Popen(command, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 180
        for port in (ports["operator_upstream"], ports["analyst_upstream"]):
            while not _serving(f"http://127.0.0.1:{port}"):
                dead = [n for n, p in started.items() if p.poll() is not None]
                if dead or time.monotonic() > deadline:
                    why = f"{dead[0]} exited" if dead else "no answer in 180 s"
                    raise StackError(f"the stack did not start ({why}); see the logs in {runtime}")
                time.sleep(0.5)
        print(
            f"operators: http://{args.listen}:{ports['operator']}  analysts (read-only): "
            f"http://{args.listen}:{ports['analyst']}  (logs in {runtime}; Ctrl-C stops everything)",
            flush=True,
        )
        while all(p.poll() is None for p in started.values()):
            time.sleep(1)
        dead = [n for n, p in started.items() if p.poll() is not None]
        print(f"stack.py: {dead[0]} exited; stopping the others (logs in {runtime})", file=sys.stderr)
    except StackError as err:
        print(f"stack.py: error: {err}", file=sys.stderr)
    stop()
    return 1


if __name__ == "__main__":
    sys.exit(main())
