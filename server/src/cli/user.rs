//! `gonio user`: accounts, straight in the database (the server need not run).

use std::io;

use clap::Subcommand;

use super::{console_audit, with_store};

#[derive(Subcommand)]
pub enum UserCommand {
    /// A new account; its password is the first line of standard input
    /// (`read -rs PW; echo "$PW" | gonio user add ana --role therapist`).
    Add {
        name: String,
        #[arg(long, value_parser = ["admin", "therapist"])]
        role: String,
        #[arg(long)]
        db: Option<String>,
    },
    /// A new password (from standard input); the account's logins end.
    Passwd {
        name: String,
        #[arg(long)]
        db: Option<String>,
    },
    /// Disables (or with --enable, enables again) an account.
    Disable {
        name: String,
        #[arg(long)]
        enable: bool,
        #[arg(long)]
        db: Option<String>,
    },
    /// Every account.
    List {
        #[arg(long)]
        db: Option<String>,
    },
}

/// The password for `gonio user`: the first line of standard input.
fn password_from_stdin() -> Result<String, String> {
    use std::io::IsTerminal;
    if io::stdin().is_terminal() {
        eprint!("password (it will show; pipe it in to hide it): ");
    }
    let mut line = String::new();
    io::stdin().read_line(&mut line).map_err(|e| format!("reading the password: {e}"))?;
    // The policy is checked where the hash is made.
    Ok(line.trim_end_matches(['\n', '\r']).to_string())
}

pub fn run(cmd: UserCommand) -> Result<(), String> {
    let db = match &cmd {
        UserCommand::Add { db, .. }
        | UserCommand::Passwd { db, .. }
        | UserCommand::Disable { db, .. }
        | UserCommand::List { db } => db.clone(),
    };
    with_store(db, |store, _| async move {
        let find = |store: gonio::records::store::Store, name: String| async move {
            match store.user_with_hash(&name).await.map_err(|e| e.to_string())? {
                Some((u, _)) => Ok(u),
                None => Err(format!("no account `{name}`")),
            }
        };
        match cmd {
            UserCommand::Add { name, role, .. } => {
                let pw = password_from_stdin()?;
                let u = gonio::auth::create_user(&store, &name, &pw, &role).await.map_err(|e| e.to_string())?;
                console_audit(&store, "user.create", None, None, format!("{} ({})", u.username, u.role)).await?;
                println!("created {} ({})", u.username, u.role);
            }
            UserCommand::Passwd { name, .. } => {
                let u = find(store.clone(), name).await?;
                let pw = password_from_stdin()?;
                let hash = gonio::auth::new_password_hash(&pw).await?;
                store.update_user(u.id, None, None, Some(&hash)).await.map_err(|e| e.to_string())?;
                console_audit(&store, "user.update", None, None, format!("{}: password reset", u.username)).await?;
                println!("new password for {}; their logins ended", u.username);
            }
            UserCommand::Disable { name, enable, .. } => {
                let u = find(store.clone(), name).await?;
                store.update_user(u.id, None, Some(!enable), None).await.map_err(|e| e.to_string())?;
                let what = if enable { "enabled" } else { "disabled" };
                console_audit(&store, "user.update", None, None, format!("{}: {what}", u.username)).await?;
                println!("{} {what}", u.username);
            }
            UserCommand::List { .. } => {
                for u in store.users().await.map_err(|e| e.to_string())? {
                    println!(
                        "{:<24} {:<10} {}{}",
                        u.username,
                        u.role,
                        u.created_at,
                        if u.disabled { "  (disabled)" } else { "" }
                    );
                }
            }
        }
        Ok(())
    })
}
