//! In-memory stores for tests, through [`store_in_memory`] (what rendering a volume file
//! directly does). Errors panic with the store's name: a test's input is supposed to be valid.

use std::path::Path;

use brickcast_store::{store_in_memory, MemStorage, Store, VolumeSource, WriteOptions};

/// `source` bricked with `opts` into an in-memory store named `name`.
pub fn memory_store(
    name: &Path,
    source: &mut dyn VolumeSource,
    opts: WriteOptions,
) -> Store<MemStorage> {
    store_in_memory(name, source, opts)
        .unwrap_or_else(|e| panic!("{}: cannot brick the test volume: {e}", name.display()))
}

/// The bytes of the store file of `source` bricked with `opts` (for tests that edit or wrap
/// them).
pub fn store_bytes(name: &Path, source: &mut dyn VolumeSource, opts: WriteOptions) -> Vec<u8> {
    memory_store(name, source, opts).storage().bytes().to_vec()
}
