//! The checks every sink makes on a call, in one place: no call once the sink is finished,
//! each stream begun once, and only streams that are open (begun and not yet ended) written
//! to. Each sink keeps its own record of open streams and asks these checks about it.

use wheelvib_wire::stream::StreamId;

use crate::SinkError;

/// The stream checks of the sink named here (the name appears in the errors).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Guard(pub &'static str);

impl Guard {
    /// Refuses any call once the sink is finished.
    pub(crate) fn live(self, finished: bool) -> Result<(), SinkError> {
        if finished {
            Err(SinkError::Finished { sink: self.0 })
        } else {
            Ok(())
        }
    }

    /// For a sink whose finished state is a handle it gives up: the handle, or the refusal.
    pub(crate) fn handle<H>(self, handle: Option<H>) -> Result<H, SinkError> {
        handle.ok_or(SinkError::Finished { sink: self.0 })
    }

    /// `begin_stream`: refuses a stream that is already open.
    pub(crate) fn begin(self, id: &StreamId, already_open: bool) -> Result<(), SinkError> {
        if already_open {
            Err(SinkError::DuplicateStream {
                sink: self.0,
                id: id.clone(),
            })
        } else {
            Ok(())
        }
    }

    /// A call on a stream: `found` is the sink's lookup of it among its open streams;
    /// refuses a stream that is not there.
    pub(crate) fn open<T>(self, id: &StreamId, found: Option<T>) -> Result<T, SinkError> {
        found.ok_or_else(|| SinkError::UnknownStream {
            sink: self.0,
            id: id.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn each_check_refuses_with_the_sinks_name_and_the_stream() {
        let g = Guard("test");
        let id = StreamId::new("t1", "c1").unwrap();
        assert!(g.live(false).is_ok());
        assert!(matches!(
            g.live(true),
            Err(SinkError::Finished { sink: "test" })
        ));
        assert_eq!(g.handle(Some(3)).unwrap(), 3);
        assert!(matches!(
            g.handle(None::<u8>),
            Err(SinkError::Finished { sink: "test" })
        ));
        assert!(g.begin(&id, false).is_ok());
        let e = g.begin(&id, true).unwrap_err();
        assert!(matches!(&e, SinkError::DuplicateStream { sink: "test", id: i } if *i == id));
        assert_eq!(e.to_string(), "test sink: stream t1/c1 begun twice");
        assert_eq!(g.open(&id, Some("x")).unwrap(), "x");
        let e = g.open(&id, None::<u8>).unwrap_err();
        assert!(matches!(&e, SinkError::UnknownStream { sink: "test", id: i } if *i == id));
        assert_eq!(
            e.to_string(),
            "test sink: unknown stream t1/c1 (not begun, or already ended)"
        );
    }
}
