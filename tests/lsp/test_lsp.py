"""End-to-end tests of `dexterc lsp` with a real client (pytest-lsp), on
the shipped missions: diagnostics appear (as `dexterc check --format json`
gives them) and clear, positions after non-ASCII text, hover, definition,
references, completion, rename, symbols and formatting."""

import asyncio
import subprocess
from pathlib import Path

from conftest import DEXTERC, check_json, uri
from lsprotocol import types
from pytest_lsp import LanguageClient

MISSION = "missions/industrial_emergency.dx"
FLEET = "missions/fleets/emergency.dx"
COMMON = "missions/fleets/common.dx"


def open_doc(client: LanguageClient, path: Path, text: str | None = None) -> str:
    text = path.read_text() if text is None else text
    doc = uri(path)
    client.text_document_did_open(
        types.DidOpenTextDocumentParams(
            text_document=types.TextDocumentItem(uri=doc, language_id="dexter", version=1, text=text)
        )
    )
    return doc


def change(client: LanguageClient, doc: str, version: int, text: str):
    client.text_document_did_change(
        types.DidChangeTextDocumentParams(
            text_document=types.VersionedTextDocumentIdentifier(uri=doc, version=version),
            content_changes=[types.TextDocumentContentChangeWholeDocument(text=text)],
        )
    )


async def diagnostics_until(client: LanguageClient, doc: str, predicate, timeout=10.0):
    """The diagnostics of `doc` once `predicate` holds for them."""
    deadline = asyncio.get_running_loop().time() + timeout
    while True:
        current = client.diagnostics.get(doc)
        if current is not None and predicate(current):
            return current
        remaining = deadline - asyncio.get_running_loop().time()
        assert remaining > 0, f"diagnostics of {doc} never satisfied the test; last: {current}"
        try:
            await asyncio.wait_for(client.wait_for_notification("textDocument/publishDiagnostics"), remaining)
        except TimeoutError:
            pass


def utf16_position(text: str, offset: int) -> tuple[int, int]:
    """The LSP position of a byte offset."""
    prefix = text.encode()[:offset].decode()
    line = prefix.count("\n")
    column = prefix[prefix.rfind("\n") + 1 :]
    return line, len(column.encode("utf-16-le")) // 2


def at(text: str, needle: str, nth: int = 0, delta: int = 0) -> types.Position:
    """The position `delta` characters into the `nth` occurrence of `needle`."""
    index = -1
    for _ in range(nth + 1):
        index = text.index(needle, index + 1)
    line, column = utf16_position(text, len(text[: index + delta].encode()))
    return types.Position(line=line, character=column)


def pos(doc: str, position: types.Position) -> dict:
    """The fields of a request about one position of a document."""
    return dict(text_document=types.TextDocumentIdentifier(uri=doc), position=position)


async def test_diagnostics_match_check_json_across_imports_and_clear(client: LanguageClient, workspace: Path):
    fleet = workspace / FLEET
    # Break the imported fleet on disk: an unknown skill (which also leaves a
    # robot of the mission without it) and a skill declared twice (reported
    # in common.dx, with a label in the fleet).
    original = fleet.read_text()
    fleet.write_text(original.replace("recharge, refill_water", "recharge, refil_water", 1) + "\nskill scan { takes 1 s }\n")
    expected = check_json(workspace, MISSION)
    files = {d["file"] for d in expected["diagnostics"]}
    assert files == {MISSION, FLEET, COMMON}

    doc = open_doc(client, workspace / MISSION)
    for file in sorted(files):
        text = (workspace / file).read_text()
        want = [d for d in expected["diagnostics"] if d["file"] == file]
        got = await diagnostics_until(client, uri(workspace / file), lambda ds, n=len(want): len(ds) == n)
        assert [(d.code, d.message) for d in got] == [(d["code"], d["message"]) for d in want]
        for d, w in zip(got, want):
            assert (d.range.start.line, d.range.start.character) == utf16_position(text, w["range"]["start"])
            assert (d.range.end.line, d.range.end.character) == utf16_position(text, w["range"]["end"])
            # Secondary labels are related information, in their own files.
            related = {(r.location.uri, r.message) for r in d.related_information}
            for label in w["labels"]:
                assert (uri(workspace / label["file"]), label["message"]) in related

    # Fixing the fleet in an open buffer (unsaved) clears them everywhere.
    open_doc(client, fleet, original)
    for file in files:
        await diagnostics_until(client, uri(workspace / file), lambda ds: len(ds) == 0)


async def test_a_typo_appears_and_clears_in_the_buffer(client: LanguageClient, workspace: Path):
    path = workspace / "missions/examples/hello.dx"
    text = path.read_text()
    doc = open_doc(client, path)
    await diagnostics_until(client, doc, lambda ds: len(ds) == 0)
    broken = text.replace("    can survey", "    can surveyy")
    change(client, doc, 2, broken)
    got = await diagnostics_until(client, doc, lambda ds: len(ds) == 1)
    assert got[0].code == "E0201" and "surveyy" in got[0].message
    assert got[0].range.start == at(broken, "surveyy")
    change(client, doc, 3, text)
    await diagnostics_until(client, doc, lambda ds: len(ds) == 0)


async def test_positions_after_non_ascii_text(client: LanguageClient, workspace: Path):
    path = workspace / "missions/examples/hello.dx"
    # Accents (2 bytes, 1 UTF-16 unit) and an emoji (4 bytes, 2 units) before the mistake.
    text = (
        path.read_text()
        .replace("    can survey\n", "")
        .replace("robot scout \"small camera drone\" {", "robot scout \"petit drône 🚁 caméra\" { can survey, sprey")
    )
    doc = open_doc(client, path, text)
    got = await diagnostics_until(client, doc, lambda ds: len(ds) == 1)
    assert got[0].range.start == at(text, "sprey")
    assert got[0].range.end == at(text, "sprey", delta=5)
    # Hover right after the emoji finds the skill.
    hover = await client.text_document_hover_async(types.HoverParams(**pos(doc, at(text, "survey, sprey", delta=2))))
    assert hover is not None and "look around with the camera" in hover.contents.value


async def test_hover_shows_description_units_skills_and_attributes(client: LanguageClient, workspace: Path):
    path = workspace / MISSION
    text = path.read_text()
    doc = open_doc(client, path)
    await diagnostics_until(client, doc, lambda ds: len(ds) == 0)

    async def hover(needle, delta=1):
        result = await client.text_document_hover_async(types.HoverParams(**pos(doc, at(text, needle, delta=delta))))
        assert result is not None, needle
        return result.contents.value

    # A skill used in a strategy, declared in the fleet: description and units.
    skill = await hover("pick_extinguisher")
    assert "grip one portable extinguisher" in skill and "takes 3 s" in skill
    # A robot type: its skills.
    robot = await hover("manipulation_uav")
    assert "skills:" in robot and "pick_extinguisher" in robot
    # A feature: its attributes.
    feature = await hover("on fire f", delta=4)
    assert "`size`: small | large" in feature
    # A rule's variable, and an attribute in its condition.
    variable = await hover("on victim v and fire f where v.severity", delta=len("on victim v and fire f where "))
    assert "an observed `victim`" in variable
    attribute = await hover("on victim v and fire f where v.severity", delta=len("on victim v and fire f where v.s"))
    assert "attribute `severity`" in attribute and "mild | severe" in attribute


async def test_definition_and_references_across_files(client: LanguageClient, workspace: Path):
    path = workspace / MISSION
    text = path.read_text()
    doc = open_doc(client, path)
    await diagnostics_until(client, doc, lambda ds: len(ds) == 0)
    fleet_text = (workspace / FLEET).read_text()

    found = await client.text_document_definition_async(
        types.DefinitionParams(**pos(doc, at(text, "pick_extinguisher", delta=3)))
    )
    assert found.uri == uri(workspace / FLEET)
    assert found.range.start == at(fleet_text, "pick_extinguisher")

    # On an import's path: the imported file.
    imported = await client.text_document_definition_async(
        types.DefinitionParams(**pos(doc, at(text, 'import "fleets/emergency.dx"', delta=10)))
    )
    assert imported.uri == uri(workspace / FLEET) and imported.range.start == types.Position(line=0, character=0)

    refs = await client.text_document_references_async(
        types.ReferenceParams(
            **pos(doc, at(text, "extinguish(f)", delta=2)),
            context=types.ReferenceContext(include_declaration=True),
        )
    )
    import re

    expected = len(re.findall(r"\bextinguish\b", re.sub(r"//.*|\"[^\"]*\"", "", text)))
    assert len(refs) == expected and all(r.uri == doc for r in refs)


async def test_completion_of_keywords_names_skills_and_values(client: LanguageClient, workspace: Path):
    path = workspace / MISSION
    text = path.read_text()
    doc = open_doc(client, path)
    await diagnostics_until(client, doc, lambda ds: len(ds) == 0)

    async def complete(buffer: str, needle: str):
        change(client, doc, complete.version, buffer)
        complete.version += 1
        items = await client.text_document_completion_async(
            types.CompletionParams(**pos(doc, at(buffer, needle, delta=len(needle))))
        )
        return {item.label for item in (items.items if hasattr(items, "items") else items)}

    complete.version = 2
    # A half-typed rule: a feature's attribute values, then its attributes.
    values = await complete(text.replace("    always inspect", "    on fire f where f.size == \n    always inspect"), "f.size == ")
    assert {"small", "large"} <= values and "explore" not in values
    attributes = await complete(text.replace("    always inspect", "    on fire f where f.\n    always inspect"), "f.")
    assert "size" in attributes
    # A robot type's skills after `does`.
    skills = await complete(text.replace("    fetch:     manipulation_uav does pick_extinguisher", "    fetch:     manipulation_uav does "), "manipulation_uav does ")
    assert "pick_extinguisher" in skills and "refill_water" not in skills
    # A place after `nearest`: feature kinds only.
    places = await complete(text.replace("pick_extinguisher at nearest extinguisher_depot", "pick_extinguisher at nearest "), "at nearest ")
    assert {"extinguisher_depot", "water_reservoir", "fire"} <= places and "survey" not in places
    # Keywords and names in scope (from imports too).
    anywhere = await complete(text.replace("    always inspect", "    always \n    always inspect"), "    always ")
    assert {"eventually", "explore", "survey", "fire"} <= anywhere


async def test_rename_a_skill_across_files(client: LanguageClient, workspace: Path):
    path = workspace / FLEET
    text = path.read_text()
    doc = open_doc(client, path)
    await diagnostics_until(client, doc, lambda ds: len(ds) == 0)
    edit = await client.text_document_rename_async(
        types.RenameParams(**pos(doc, at(text, "skill pick_extinguisher", delta=8)), new_name="grab_extinguisher")
    )
    changes = edit.changes
    mission_uri = uri(workspace / MISSION)
    assert doc in changes and mission_uri in changes
    assert all(e.new_text == "grab_extinguisher" for edits in changes.values() for e in edits)
    mission_text = (workspace / MISSION).read_text()
    assert len(changes[mission_uri]) == mission_text.count("pick_extinguisher")
    assert len(changes[doc]) == text.count("pick_extinguisher")
    # Applying the edits gives files that still check clean.
    for target, edits in changes.items():
        file = Path(target.removeprefix("file://"))
        lines = file.read_text().split("\n")
        for e in sorted(edits, key=lambda e: (e.range.start.line, e.range.start.character), reverse=True):
            line = lines[e.range.start.line]
            lines[e.range.start.line] = line[: e.range.start.character] + e.new_text + line[e.range.end.character :]
        file.write_text("\n".join(lines))
    assert check_json(workspace, MISSION)["summary"]["errors"] == 0


async def test_rename_refuses_a_reserved_word(client: LanguageClient, workspace: Path):
    path = workspace / FLEET
    text = path.read_text()
    doc = open_doc(client, path)
    await diagnostics_until(client, doc, lambda ds: len(ds) == 0)
    try:
        await client.text_document_rename_async(
            types.RenameParams(**pos(doc, at(text, "skill refill_water", delta=8)), new_name="task")
        )
    except Exception as error:  # the server answers with an error response
        assert "reserved" in str(error)
    else:
        raise AssertionError("renaming to a keyword was accepted")


async def test_symbols_and_formatting(client: LanguageClient, workspace: Path):
    path = workspace / "missions/examples/strategies.dx"
    text = path.read_text()
    doc = open_doc(client, path)
    await diagnostics_until(client, doc, lambda ds: len(ds) == 0)
    symbols = await client.text_document_document_symbol_async(
        types.DocumentSymbolParams(text_document=types.TextDocumentIdentifier(uri=doc))
    )
    names = {s.name for s in symbols}
    assert {"fire", "depot_yard", "fire_drone", "extinguish", "Put out every fire"} <= names
    assert "extinguish (smother with sand)" in names
    found = await client.workspace_symbol_async(types.WorkspaceSymbolParams(query="extinguisher"))
    assert any(s.name == "pick_extinguisher" and s.location.uri == uri(workspace / FLEET) for s in found)

    edits = await client.text_document_formatting_async(
        types.DocumentFormattingParams(
            text_document=types.TextDocumentIdentifier(uri=doc),
            options=types.FormattingOptions(tab_size=4, insert_spaces=True),
        )
    )
    scratch = workspace / "scratch.dx"
    scratch.write_text(text)
    subprocess.run([DEXTERC, "fmt", str(scratch)], check=True)
    formatted = scratch.read_text()
    if formatted == text:
        assert edits == []
    else:
        assert len(edits) == 1 and edits[0].new_text == formatted
