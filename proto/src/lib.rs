//! `rtrt-proto`: the wire protocol between master and workers.
