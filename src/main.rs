fn main() {
    println!("bsmc");
}
