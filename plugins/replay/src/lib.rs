//! `replay`: an `llm-provider` plugin that answers from a cassette
//! (`dexter-cassette/1`), bit for bit, and fails loudly on a request the
//! cassette lacks. It has no file access: the host reads the cassette the
//! operator names and hands its text over as the config value `cassette`
//! (recording is the host's `Recorder`, around any provider).

use std::cell::RefCell;

use dexter_chat::bindings::dexter::llm::types::{Completion, LlmError, ProviderInfo, Request};
use dexter_chat::{Guest, config, export_provider, log};
use dexter_llm::LlmProvider;
use dexter_llm::cassette::{Cassette, Replay};

thread_local! {
    static REPLAY: RefCell<Option<Result<Replay, String>>> = const { RefCell::new(None) };
}

fn load() -> Result<Replay, String> {
    let text =
        config::get("cassette").ok_or("no cassette: the host passes it as the config value `cassette`")?;
    let name = config::get("cassette_name").unwrap_or_else(|| "cassette".to_string());
    let cassette = Cassette::parse(&text).map_err(|e| format!("{name}: {e}"))?;
    Ok(Replay::new(name, cassette))
}

struct ReplayPlugin;

impl Guest for ReplayPlugin {
    fn info() -> ProviderInfo {
        dexter_chat::info("replay", Vec::new())
    }

    fn complete(request: Request) -> Result<Completion, LlmError> {
        let request = dexter_chat::from_wit_request(request);
        REPLAY.with(|slot| {
            let mut slot = slot.borrow_mut();
            let replay = slot.get_or_insert_with(load);
            let answer = match replay {
                Ok(replay) => replay.complete(&request).map_err(|e| e.message),
                Err(e) => Err(e.clone()),
            };
            // Failing loudly: a missing answer is the plugin failing, which the
            // host reports naming the plugin, never a made-up answer.
            match answer {
                Ok(answer) => dexter_chat::to_wit_answer(answer),
                Err(message) => {
                    log::log(log::Level::Error, &message);
                    panic!("{message}")
                }
            }
        })
    }
}

export_provider!(ReplayPlugin);
