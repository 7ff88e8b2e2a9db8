"""The client fixture: `dexterc lsp` started from the binary that
tests/lsp.rs names in DEXTERC, on a copy of the shipped missions in a
temporary workspace folder (so tests can break files on disk)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import pytest_lsp
from lsprotocol import types
from pytest_lsp import ClientServerConfig, LanguageClient

ROOT = Path(__file__).resolve().parents[2]
DEXTERC = os.environ.get("DEXTERC", str(ROOT / "target" / "debug" / "dexterc"))


@pytest.fixture
def workspace(tmp_path):
    """A copy of missions/ to work on."""
    shutil.copytree(ROOT / "missions", tmp_path / "missions")
    return tmp_path


def check_json(folder: Path, *files: str) -> dict:
    """`dexterc check --format json` run from `folder`, as the README says."""
    import json

    out = subprocess.run([DEXTERC, "check", "--format", "json", *files], cwd=folder, capture_output=True, text=True)
    return json.loads(out.stdout)


def uri(path: Path) -> str:
    return path.resolve().as_uri()


@pytest_lsp.fixture(config=ClientServerConfig(server_command=[DEXTERC, "lsp"]))
async def client(lsp_client: LanguageClient, workspace):
    lsp_client.workspace_folder = workspace
    await lsp_client.initialize_session(
        types.InitializeParams(
            capabilities=pytest_lsp.client_capabilities("visual-studio-code"),
            root_uri=uri(workspace),
            workspace_folders=[types.WorkspaceFolder(uri=uri(workspace), name="missions")],
            initialization_options={"debounceMs": 5},
        )
    )
    yield
    await lsp_client.shutdown_session()


if not Path(DEXTERC).exists():
    sys.exit(f"{DEXTERC} not found: build it with `cargo build` first")
