#!/usr/bin/env python3
"""Checks an hpgr recording (MCAP) with the reference Python readers.

    python3 tests/python/check_mcap.py FILE [--expect-topic TOPIC ...]

- reads FILE with the `mcap` package, CRCs validated (chunks, attachments, summary);
- decodes every message with `mcap_protobuf.decoder.DecoderFactory`, from the file's own schemas
  (each message on its own, so that every bad message is reported);
- checks every `foxglove.*` channel against `foxglove_schemas_protobuf`: the schema's message has
  the fields of the class of that name, each message parses with that class, re-encodes to the
  same bytes as the file's own decoding and has no unknown fields, and its timestamps are the
  log time;
- checks every scalar channel (metadata `hpgr.channel_kind = scalars`): only `double` fields, each
  message holds every field once (zeros included);
- checks that log times never decrease (file order), that publish time = log time, and that the
  summary's statistics match the messages;
- with --expect-topic, that each such topic has at least one message.

Prints one line per topic and exits 0, or prints every failure and exits 1. Exits 3 when a Python
package is missing (install: python3 -m pip install mcap mcap-protobuf-support
foxglove-schemas-protobuf).
"""

import argparse
import importlib
import sys

MISSING_PACKAGES_EXIT = 3
PACKAGES = "mcap mcap-protobuf-support foxglove-schemas-protobuf"

try:
    from google.protobuf import descriptor as pb_descriptor
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory
    import foxglove_schemas_protobuf  # noqa: F401  (checked here, used through importlib)
except ImportError as error:
    print(
        f"check_mcap: missing Python package ({error}); install with: "
        f"python3 -m pip install {PACKAGES}",
        file=sys.stderr,
    )
    sys.exit(MISSING_PACKAGES_EXIT)

try:  # protobuf >= 4.21
    from google.protobuf.unknown_fields import UnknownFieldSet
except ImportError:  # pragma: no cover
    UnknownFieldSet = None

MCAP_MAGIC = b"\x89MCAP0\r\n"
SCALAR_KIND_KEY = "hpgr.channel_kind"
SCALAR_KIND = "scalars"
MAX_FAILURES_SHOWN = 30


def seconds(ns):
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def varint_len(value):
    n = 1
    while value >= 0x80:
        value >>= 7
        n += 1
    return n


def field_kind(field):
    label = "repeated" if is_repeated(field) else "singular"
    return field.name, field.type, label


def compare_descriptors(ours, theirs, path, notes, seen=None):
    """Differences between two message descriptors, recursively, as failure texts. Fields that
    only one side has (a newer or older schema version) go to `notes` instead."""
    if seen is None:
        seen = set()
    if (ours.full_name, theirs.full_name) in seen:
        return []
    seen.add((ours.full_name, theirs.full_name))
    failures = []
    if ours.full_name != theirs.full_name:
        failures.append(f"{path}: message {ours.full_name} vs {theirs.full_name}")
        return failures
    our_fields = {f.number: f for f in ours.fields}
    their_fields = {f.number: f for f in theirs.fields}
    for number in sorted(set(our_fields) | set(their_fields)):
        a, b = our_fields.get(number), their_fields.get(number)
        if a is None or b is None:
            field = a or b
            side = "the file's schema" if b is None else "foxglove_schemas_protobuf"
            notes.append(f"{path}.{field.name} (field {number}) is only in {side}")
            continue
        if field_kind(a) != field_kind(b):
            failures.append(f"{path}: field {number} is {field_kind(a)} vs {field_kind(b)}")
            continue
        if a.type == pb_descriptor.FieldDescriptor.TYPE_MESSAGE:
            failures.extend(
                compare_descriptors(
                    a.message_type, b.message_type, f"{path}.{a.name}", notes, seen
                )
            )
        elif a.type == pb_descriptor.FieldDescriptor.TYPE_ENUM:
            va = {v.number: v.name for v in a.enum_type.values}
            vb = {v.number: v.name for v in b.enum_type.values}
            for n in set(va) & set(vb):
                if va[n] != vb[n]:
                    failures.append(f"{path}.{a.name}: enum value {n} is {va[n]} vs {vb[n]}")
    return failures


def is_repeated(field):
    try:
        return field.is_repeated
    except AttributeError:  # older protobuf
        return field.label == pb_descriptor.FieldDescriptor.LABEL_REPEATED


def unknown_fields(message, path=""):
    """Paths of the (sub)messages that hold fields unknown to their class."""
    if UnknownFieldSet is None:
        return []
    found = []
    if len(UnknownFieldSet(message)) > 0:
        found.append(path or "<top>")
    for field, value in message.ListFields():
        if field.type != pb_descriptor.FieldDescriptor.TYPE_MESSAGE:
            continue
        if is_repeated(field):
            for i, item in enumerate(value):
                found.extend(unknown_fields(item, f"{path}.{field.name}[{i}]"))
        else:
            found.extend(unknown_fields(value, f"{path}.{field.name}"))
    return found


def timestamp_ns(stamp):
    return stamp.seconds * 1_000_000_000 + stamp.nanos


class Checker:
    def __init__(self, path):
        self.path = path
        self.failures = []
        self.foxglove_classes = {}
        self.checked_schemas = set()
        self.per_channel = {}
        self.notes = []

    def fail(self, text):
        self.failures.append(text)

    def foxglove_class(self, schema_name):
        if schema_name in self.foxglove_classes:
            return self.foxglove_classes[schema_name]
        short = schema_name[len("foxglove.") :]
        cls = None
        try:
            module = importlib.import_module(f"foxglove_schemas_protobuf.{short}_pb2")
            cls = getattr(module, short)
        except (ImportError, AttributeError):
            self.fail(
                f"schema {schema_name}: no class {short} in foxglove_schemas_protobuf"
            )
        self.foxglove_classes[schema_name] = cls
        return cls

    def check_foxglove(self, channel, schema, message, decoded, index):
        cls = self.foxglove_class(schema.name)
        if cls is None:
            return
        where = f"{channel.topic} message {index} at {seconds(message.log_time)} s"
        if schema.id not in self.checked_schemas:
            self.checked_schemas.add(schema.id)
            for text in compare_descriptors(
                decoded.DESCRIPTOR, cls.DESCRIPTOR, schema.name, self.notes
            ):
                self.fail(f"{channel.topic}: the file's schema differs from foxglove's: {text}")
        try:
            parsed = cls.FromString(message.data)
        except Exception as error:  # noqa: BLE001 (any parse error is a failure)
            self.fail(f"{where}: does not parse as {cls.DESCRIPTOR.full_name}: {error}")
            return
        unknown = unknown_fields(parsed)
        if unknown:
            self.fail(f"{where}: fields unknown to {schema.name} in {', '.join(unknown)}")
        if parsed.SerializeToString(deterministic=True) != decoded.SerializeToString(
            deterministic=True
        ):
            self.fail(f"{where}: decodes differently with the file's schema and with {schema.name}")
        stamps = []
        if schema.name == "foxglove.FrameTransforms":
            stamps = [t.timestamp for t in parsed.transforms]
        elif schema.name in ("foxglove.PointCloud", "foxglove.Log"):
            stamps = [parsed.timestamp]
        for stamp in stamps:
            if timestamp_ns(stamp) != message.log_time:
                self.fail(
                    f"{where}: timestamp {timestamp_ns(stamp)} ns is not the log time "
                    f"{message.log_time} ns"
                )
                break

    def check_scalars(self, channel, schema, message, decoded, index):
        where = f"{channel.topic} message {index} at {seconds(message.log_time)} s"
        fields = decoded.DESCRIPTOR.fields
        if schema.id not in self.checked_schemas:
            self.checked_schemas.add(schema.id)
            for field in fields:
                if field.type != pb_descriptor.FieldDescriptor.TYPE_DOUBLE or is_repeated(field):
                    self.fail(f"{channel.topic}: scalar field {field.name} is not a single double")
        expected = sum(varint_len(f.number << 3 | 1) + 8 for f in fields)
        if len(message.data) != expected:
            self.fail(
                f"{where}: {len(message.data)} bytes, but {len(fields)} double fields written "
                f"once each take {expected}"
            )
        unknown = unknown_fields(decoded)
        if unknown:
            self.fail(f"{where}: unknown fields in {', '.join(unknown)}")

    def run(self, expect_topics):
        with open(self.path, "rb") as stream:
            stream.seek(0, 2)
            size = stream.tell()
            stream.seek(max(size - len(MCAP_MAGIC), 0))
            if size < 2 * len(MCAP_MAGIC) or stream.read() != MCAP_MAGIC:
                self.fail(
                    "the file does not end with MCAP's magic bytes: it was not finished (the run "
                    "was killed, or is still writing it)"
                )
                return self.report()
            stream.seek(0)
            reader = make_reader(stream, validate_crcs=True)
            factory = DecoderFactory()
            decoders = {}
            header = reader.get_header()
            summary = reader.get_summary()
            if summary is None:
                self.fail("no summary section: the file was not finished")
            last_time = None
            last_topic = None
            count = 0
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                count += 1
                stats = self.per_channel.setdefault(
                    channel.id,
                    {"channel": channel, "schema": schema, "count": 0, "first": None, "last": None},
                )
                index = stats["count"]
                stats["count"] += 1
                t = message.log_time
                stats["first"] = t if stats["first"] is None else min(stats["first"], t)
                stats["last"] = t if stats["last"] is None else max(stats["last"], t)
                if last_time is not None and t < last_time:
                    self.fail(
                        f"{channel.topic} message {index}: log time {t} ns is before "
                        f"{last_time} ns of the previous message (on {last_topic})"
                    )
                last_time, last_topic = t, channel.topic
                if message.publish_time != t:
                    self.fail(
                        f"{channel.topic} message {index}: publish time {message.publish_time} "
                        f"ns is not the log time {t} ns"
                    )
                if channel.message_encoding != "protobuf" or schema is None:
                    self.fail(f"{channel.topic}: not a protobuf channel with a schema")
                    continue
                if channel.id not in decoders:
                    try:
                        decoders[channel.id] = factory.decoder_for(
                            channel.message_encoding, schema
                        )
                    except Exception as error:  # noqa: BLE001
                        decoders[channel.id] = None
                        self.fail(f"{channel.topic}: schema {schema.name} is not usable: {error}")
                    else:
                        if decoders[channel.id] is None:
                            self.fail(f"{channel.topic}: no protobuf decoder for its schema")
                decoder = decoders[channel.id]
                if decoder is None:
                    continue
                try:
                    decoded = decoder(message.data)
                except Exception as error:  # noqa: BLE001
                    self.fail(
                        f"{channel.topic} message {index} at {seconds(t)} s: does not decode "
                        f"with the file's schema {schema.name}: {error}"
                    )
                    continue
                if schema.name.startswith("foxglove."):
                    self.check_foxglove(channel, schema, message, decoded, index)
                elif channel.metadata.get(SCALAR_KIND_KEY) == SCALAR_KIND:
                    self.check_scalars(channel, schema, message, decoded, index)
            metadata = [(m.name, len(m.metadata)) for m in reader.iter_metadata()]
            attachments = [(a.name, a.media_type, len(a.data)) for a in reader.iter_attachments()]

        if summary is not None:
            for channel_id, channel in summary.channels.items():
                self.per_channel.setdefault(
                    channel_id,
                    {
                        "channel": channel,
                        "schema": summary.schemas.get(channel.schema_id),
                        "count": 0,
                        "first": None,
                        "last": None,
                    },
                )
            statistics = summary.statistics
            if statistics is None:
                self.fail("the summary has no statistics record")
            else:
                if statistics.message_count != count:
                    self.fail(
                        f"statistics count {statistics.message_count} messages, "
                        f"the file holds {count}"
                    )
                for channel_id, stats in self.per_channel.items():
                    listed = statistics.channel_message_counts.get(channel_id, 0)
                    if listed != stats["count"]:
                        self.fail(
                            f"{stats['channel'].topic}: statistics count {listed} messages, "
                            f"the file holds {stats['count']}"
                        )
                if count:
                    firsts = [s["first"] for s in self.per_channel.values() if s["count"]]
                    lasts = [s["last"] for s in self.per_channel.values() if s["count"]]
                    if (statistics.message_start_time, statistics.message_end_time) != (
                        min(firsts),
                        max(lasts),
                    ):
                        self.fail("the statistics' start and end times are not the messages'")

        topics = {s["channel"].topic: s for s in self.per_channel.values()}
        for topic in expect_topics:
            if topic not in topics:
                self.fail(f"expected topic {topic} is not in the file")
            elif topics[topic]["count"] == 0:
                self.fail(f"expected topic {topic} has no message")

        print(f"{self.path}: library {header.library!r}, profile {header.profile!r}")
        for topic in sorted(topics):
            s = topics[topic]
            schema_name = s["schema"].name if s["schema"] is not None else "(no schema)"
            span = (
                f"{seconds(s['first'])} s .. {seconds(s['last'])} s" if s["count"] else "no time"
            )
            print(f"  {topic}: {schema_name}, {s['count']} messages, {span}")
        for name, entries in metadata:
            print(f"  metadata {name}: {entries} entries")
        for name, media_type, size in attachments:
            print(f"  attachment {name}: {media_type}, {size} bytes")
        for text in self.notes:
            print(f"  note: {text}")

        if self.failures:
            return self.report()
        print(
            f"check_mcap: OK: {count} messages on {len(topics)} channels, "
            f"{len(metadata)} metadata records, {len(attachments)} attachments"
        )
        return 0

    def report(self):
        """Prints the failures; the exit status."""
        if self.failures:
            for text in self.failures[:MAX_FAILURES_SHOWN]:
                print(f"check_mcap: FAIL: {text}", file=sys.stderr)
            if len(self.failures) > MAX_FAILURES_SHOWN:
                print(
                    f"check_mcap: ... and {len(self.failures) - MAX_FAILURES_SHOWN} more failures",
                    file=sys.stderr,
                )
            print(f"check_mcap: {self.path}: {len(self.failures)} failures", file=sys.stderr)
            return 1
        return 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file", help="the MCAP recording")
    parser.add_argument(
        "--expect-topic",
        action="append",
        default=[],
        metavar="TOPIC",
        help="a topic that must have at least one message (repeatable)",
    )
    args = parser.parse_args()
    checker = Checker(args.file)
    try:
        return checker.run(args.expect_topic)
    except Exception as error:  # noqa: BLE001 (a reader error is a failure with its message)
        for text in checker.failures[:MAX_FAILURES_SHOWN]:
            print(f"check_mcap: FAIL: {text}", file=sys.stderr)
        print(
            f"check_mcap: FAIL: {args.file}: cannot be read: {type(error).__name__}: {error}",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
