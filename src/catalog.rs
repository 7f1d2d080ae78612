//! `crto list tasks|methods|providers`: what a workflow can name, with what
//! each is. Tasks are described from their specs, so the list cannot drift
//! from what runs.

use crate::llm::Provider;
use crate::sim::TaskKind;
use crate::types::Choice;
use crate::workflow::Method;

/// What `crto list` lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Listing {
    Tasks,
    Methods,
    Providers,
}

/// The listing's text, one name a line with what it is.
pub fn list(what: Listing) -> String {
    let rows: Vec<(String, String)> = match what {
        Listing::Tasks => TaskKind::ALL
            .into_iter()
            .map(|kind| {
                let spec = kind.spec();
                let mut about = format!(
                    "scenes/{}, horizon {}, success when goalDist <= {} m",
                    kind.scene_file(),
                    spec.horizon,
                    spec.success_threshold
                );
                if !spec.obstacle_bodies.is_empty() {
                    about.push_str(&format!(
                        " and no arm contact with the {} at any step",
                        spec.obstacle_bodies.join(" or ")
                    ));
                }
                if kind.configurations() > 1 {
                    about.push_str(&format!(
                        "; {} fixed configurations (task.configuration)",
                        kind.configurations()
                    ));
                }
                (kind.name().to_owned(), about)
            })
            .chain(std::iter::once((
                "custom".to_owned(),
                "your own scene: [task] names its TCP, object and goal sites, its fixture \
                 and ranges (docs/tasks.md)"
                    .to_owned(),
            )))
            .collect(),
        Listing::Methods => [
            (Method::Crto, "the LLM phase (llm.steps), then the LQR loop seeded with it"),
            (Method::Lgc, "the LQR loop alone, from the initial controller"),
            (Method::Lcct, "the LLM phase alone, over the whole horizon"),
        ]
        .into_iter()
        .map(|(m, what)| (m.as_str().to_owned(), what.to_owned()))
        .collect(),
        Listing::Providers => [
            (Provider::Openai, "an LLM behind any OpenAI-compatible /chat/completions endpoint (llm.base_url, llm.model)"),
            (Provider::Oracle, "an oracle, not an LLM: the task's scripted expert, which reads privileged positions; a bound, never evidence about LLMs"),
            (Provider::Feedback, "a non-privileged stand-in for a reasoning LLM: it reads only the messages"),
            (Provider::Still, "a control: the zero action at every step"),
            (Provider::Replay, "the replies of an earlier run's llm.jsonl (llm.replay)"),
        ]
        .into_iter()
        .map(|(p, what)| (p.spelling(), what.to_owned()))
        .collect(),
    };
    let width = rows.iter().map(|(name, _)| name.len()).max().unwrap_or(0);
    rows.iter()
        .map(|(name, what)| format!("{name:<width$}  {what}\n"))
        .collect()
}
