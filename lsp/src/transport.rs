//! The stdio transport: LSP's `Content-Length` frames to messages and
//! back, on two threads.
//!
//! `lsp-server`'s own stdio transport ends the connection at the first
//! frame it cannot read (a body that is not UTF-8 or not a JSON-RPC
//! message); a server must outlive a confused client, so this one reports
//! such a frame on stderr, skips it and reads on. Only the end of input
//! (or an I/O error) ends it.

use std::io::{self, BufRead, Write};

use lsp_server::{Connection, Message};

/// One frame read from the client.
#[derive(Debug)]
pub enum Frame {
    Message(Message),
    /// A frame that could not be read, and why; skipped.
    Malformed(String),
}

/// Reads the next frame; `None` at the end of input.
pub fn read_frame(input: &mut impl BufRead) -> io::Result<Option<Frame>> {
    let mut length = None;
    let mut bad_header = None;
    let mut line = Vec::new();
    loop {
        line.clear();
        if input.read_until(b'\n', &mut line)? == 0 {
            return Ok(None);
        }
        let header = line.strip_suffix(b"\n").unwrap_or(&line);
        let header = header.strip_suffix(b"\r").unwrap_or(header);
        if header.is_empty() {
            break;
        }
        let text = String::from_utf8_lossy(header);
        match text.split_once(':') {
            Some((name, value)) if name.trim().eq_ignore_ascii_case("content-length") => {
                match value.trim().parse::<usize>() {
                    Ok(n) => length = Some(n),
                    Err(_) => bad_header = Some(format!("bad Content-Length `{}`", value.trim())),
                }
            }
            Some(_) => {}
            None => bad_header = Some(format!("malformed header `{text}`")),
        }
    }
    let Some(length) = length else {
        return Ok(Some(Frame::Malformed(bad_header.unwrap_or_else(|| "no Content-Length".into()))));
    };
    // A frame larger than any mission's text is refused, not allocated.
    if length > 256 << 20 {
        return Ok(Some(Frame::Malformed(format!("a frame of {length} bytes"))));
    }
    let mut body = vec![0; length];
    input.read_exact(&mut body)?;
    Ok(Some(match serde_json::from_slice::<Message>(&body) {
        Ok(message) => Frame::Message(message),
        Err(error) => Frame::Malformed(format!("not a JSON-RPC message: {error}")),
    }))
}

/// A connection on stdin/stdout, and the writer thread to join at the end
/// (so every response is flushed before the process exits).
pub fn stdio() -> (Connection, std::thread::JoinHandle<()>) {
    let (to_server, from_client) = crossbeam_channel::unbounded::<Message>();
    let (to_client, outgoing) = crossbeam_channel::unbounded::<Message>();
    // The reader is not joined: it may be blocked on stdin when the loop
    // ends, and the process ends with it.
    let _reader = std::thread::spawn(move || {
        let mut stdin = io::stdin().lock();
        loop {
            match read_frame(&mut stdin) {
                Ok(Some(Frame::Message(message))) => {
                    let exit = matches!(&message, Message::Notification(n) if n.method == "exit");
                    if to_server.send(message).is_err() || exit {
                        break;
                    }
                }
                Ok(Some(Frame::Malformed(why))) => eprintln!("dexterc lsp: skipped a frame: {why}"),
                Ok(None) | Err(_) => break,
            }
        }
    });
    let writer = std::thread::spawn(move || {
        let mut stdout = io::stdout().lock();
        for message in outgoing {
            if message.write(&mut stdout).is_err() {
                break;
            }
        }
        let _ = stdout.flush();
    });
    (Connection { sender: to_client, receiver: from_client }, writer)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(body: &[u8]) -> Vec<u8> {
        let mut out = format!("Content-Length: {}\r\n\r\n", body.len()).into_bytes();
        out.extend_from_slice(body);
        out
    }

    /// Reading `bytes` to the end: the messages and the number skipped.
    pub fn read_all(mut bytes: &[u8]) -> (Vec<Message>, usize) {
        let (mut messages, mut skipped) = (Vec::new(), 0);
        while let Ok(Some(frame)) = read_frame(&mut bytes) {
            match frame {
                Frame::Message(m) => messages.push(m),
                Frame::Malformed(_) => skipped += 1,
            }
        }
        (messages, skipped)
    }

    #[test]
    fn bad_frames_are_skipped_and_reading_goes_on() {
        let mut input = Vec::new();
        input.extend(frame(b"{\"jsonrpc\":\"2.0\",\"method\":\"initialized\",\"params\":{}}"));
        input.extend(frame(b"\xff\xfe not utf-8"));
        input.extend(frame(b"{\"no\": \"method\"}"));
        input.extend(b"Content-Length: lots\r\n\r\n");
        input.extend(b"X-Nonsense\r\n\r\n");
        input.extend(frame(b"{\"jsonrpc\":\"2.0\",\"id\":1,\"method\":\"shutdown\"}"));
        let (messages, skipped) = read_all(&input);
        assert_eq!(skipped, 4);
        assert_eq!(messages.len(), 2);
        assert!(matches!(&messages[1], Message::Request(r) if r.method == "shutdown"));
    }

    #[test]
    fn a_truncated_frame_ends_the_input() {
        let mut input = frame(b"{\"jsonrpc\":\"2.0\",\"method\":\"initialized\",\"params\":{}}");
        input.extend(b"Content-Length: 100\r\n\r\n{\"jsonrpc\"");
        let (messages, skipped) = read_all(&input);
        assert_eq!((messages.len(), skipped), (1, 0));
    }
}
