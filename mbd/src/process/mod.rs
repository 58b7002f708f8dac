//! The `process` model: an MBD unit served by the `hpgr-mbd` executable over stdin/stdout.
