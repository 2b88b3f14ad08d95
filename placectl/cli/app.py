import typer
app = typer.Typer()
@app.command()
def encode(): print("hi")
def main(): app()
