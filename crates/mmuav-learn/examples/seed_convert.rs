//! Converts a seed LSTM weights file (`.pth` or `.safetensors`) to this project's safetensors
//! layout (PyTorch's names): `cargo run -p mmuav-learn --example seed_convert -- IN OUT`.
//! It made `models/default/seed/lstm.safetensors` from the public code's shipped
//! `lstm_model.pth`.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(input), Some(output)) = (args.next(), args.next()) else {
        return Err("usage: seed_convert IN OUT".into());
    };
    let model = mmuav_learn::SeedLstm::load(&PathBuf::from(&input))?;
    model.save(&PathBuf::from(&output))?;
    eprintln!("{input} -> {output}");
    Ok(())
}
