"""End-to-end: the files ``amfc run`` writes, read with the tools a user has.

The MCAP file is read with the Python ``mcap`` package (schemas, channels, metadata, and every
message equal to its CSV row, field by field); the CSV with the standard ``csv`` module (Python's
float parsing is exact, so the shortest round-trip text compares bit for bit).

The binary is ``$AMFC_BIN`` (``scripts/test.sh`` builds it), else ``target/release/amfc`` or
``target/debug/amfc``; none is a failure.
"""

import csv
import json
import os
import subprocess
from pathlib import Path

import pytest

mcap_reader = pytest.importorskip("mcap.reader")

ROOT = Path(__file__).resolve().parent.parent
COLUMNS = [
    "t_s",
    "r_m_per_s",
    "v_model_m_per_s",
    "v_m_per_s",
    "a_m_per_s2",
    "p_l_pa",
    "i_ma",
    "f_load_n",
    "a_model_m_per_s2",
]


def amfc_bin():
    """The CLI binary: $AMFC_BIN (set by scripts/test.sh), else target/ci, target/release or
    target/debug. None found is a failure, never a skip: a test that cannot run is not a pass."""
    given = os.environ.get("AMFC_BIN")
    if given:
        if not Path(given).is_file():
            pytest.fail(f"AMFC_BIN={given} does not exist")
        return given
    for p in ("ci", "release", "debug"):
        c = ROOT / "target" / p / "amfc"
        if c.is_file():
            return str(c)
    pytest.fail("no amfc binary: run `cargo build -p amfc-cli` or set AMFC_BIN")


@pytest.fixture(scope="module")
def fig4a_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    done = subprocess.run(
        [amfc_bin(), "run", "scenarios/fig4a.toml", "--out-dir", str(out), "--json"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["scenario"] == "fig4a"
    return out


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(x) for x in r] for r in rows[1:]]


def test_csv_header_and_rows(fig4a_out):
    for controller in ("model", "amfc", "pid"):
        header, rows = read_csv(fig4a_out / f"fig4a-{controller}.csv")
        assert header == COLUMNS
        assert len(rows) == 4001
        assert rows[-1][0] == pytest.approx(0.2)


def test_mcap_schemas_channels_metadata_and_messages_equal_the_csv(fig4a_out):
    with open(fig4a_out / "fig4a.mcap", "rb") as f:
        reader = mcap_reader.make_reader(f)
        summary = reader.get_summary()
        topics = sorted(c.topic for c in summary.channels.values())
        assert topics == ["/amfc", "/model", "/pid"]
        for channel in summary.channels.values():
            assert channel.message_encoding == "json"
            schema = summary.schemas[channel.schema_id]
            assert schema.name == "amfc.Sample"
            assert schema.encoding == "jsonschema"
            js = json.loads(schema.data)
            assert js["type"] == "object"
            assert sorted(js["properties"]) == sorted(COLUMNS)
        assert summary.statistics.message_count == 3 * 4001
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)

        metadata = list(reader.iter_metadata())
        assert [m.name for m in metadata] == ["amfc"]
        assert metadata[0].metadata["scenario"] == "fig4a"
        assert "[plant]" in metadata[0].metadata["scenario_toml"]

        messages = {}
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            messages.setdefault(channel.topic, []).append(message)

    for controller in ("model", "amfc", "pid"):
        header, rows = read_csv(fig4a_out / f"fig4a-{controller}.csv")
        got = messages[f"/{controller}"]
        assert len(got) == len(rows)
        for k, (message, row) in enumerate(zip(got, rows)):
            fields = json.loads(message.data)
            assert list(fields) == header, "fields in CSV order"
            assert [fields[c] for c in header] == row, f"/{controller} sample {k}"
            assert message.log_time == round(row[0] * 1e9)
            assert message.publish_time == message.log_time
