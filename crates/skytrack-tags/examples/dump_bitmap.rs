//! Prints a tag bitmap as rows of 0/255 (for inspection and the Python peer checks).

use skytrack_tags::FamilyBitmap;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(fam), Some(id)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: dump_bitmap FAMILY ID");
        std::process::exit(2);
    };
    let run = || -> Result<(), Box<dyn std::error::Error>> {
        let b = skytrack_tags::TagFamily::from_name(fam)?.bitmap(id.parse()?)?;
        for row in b.cells.chunks(b.total_width as usize) {
            let r: Vec<String> = row.iter().map(|c| c.to_string()).collect();
            println!("{}", r.join(" "));
        }
        Ok(())
    };
    if let Err(e) = run() {
        eprintln!("dump_bitmap: {e}");
        std::process::exit(1);
    }
}
