// The program of the link checks (tests/CMakeLists.txt): a stage library linked whole, with only
// the libraries it declares, must resolve every symbol; the check is that this links.
int main() { return 0; }
