"""Copy a bag, optionally keeping only some topics or a time window (e.g. strip a simulation bag to
the hardware-contract topics). Payloads, timestamps, schemas and QoS metadata are kept as they are."""

from mike_ros.bag.reader import BagReader
from mike_ros.bag.writer import BagWriter
from mike_ros.errors import UserError


def copy_bag(src, dst, topics=None, start_ns=None, end_ns=None, compression="zstd", **writer_kw):
    """Write the selected messages of bag ``src`` to a new bag ``dst``; returns ``{topic: count}``.

    ``topics``: names to keep (None: all). Missing names are a UserError (a typo would otherwise
    give an empty bag silently). Warnings about damage in ``src`` are passed on by the reader."""
    with BagReader(src) as r:
        keep = sorted(r.topics) if topics is None else list(dict.fromkeys(topics))
        missing = [t for t in keep if t not in r.topics]
        if missing:
            raise UserError(f"topic(s) {', '.join(missing)} not in bag {src}; it has: "
                            f"{', '.join(sorted(r.topics)) or 'no topics'}")
        with BagWriter(dst, compression=compression, **writer_kw) as w:
            for name in keep:
                t = r.topics[name]
                w.add_topic(name, t.type, qos=list(t.qos), definition=t.definition,
                            type_hash=t.type_hash)
            for m in r.messages(topics=keep, start_ns=start_ns, end_ns=end_ns):
                w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
            return w.counts
